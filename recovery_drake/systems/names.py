"""The names of the recovery system's diagrams and subsystems, one definition each.

Factories name what they add by these constants, and every lookup
(``GetSubsystemByName``) uses them too.
"""

# The diagrams.
RECOVERY_DIAGRAM = "recovery_system"
QUADROTOR_CONTROL_DIAGRAM = "quadrotor_control"
QUADROTOR_PLANT_DIAGRAM = "quadrotor_plant"
ARM_CONTROL_DIAGRAM = "arm_control"
RECOVERY_SCENE_DIAGRAM = "recovery_scene"
SIMULATION_DIAGRAM = "recovery_simulation"
ARM_CLOSED_LOOP_DIAGRAM = "arm_closed_loop"
# The simulation diagram's VectorLogSink of the logged outputs (systems/simulation.py).
TRAJECTORY_LOGGER = "trajectory_logger"
# The subsystems.
QUADROTOR = "quadrotor"
CASCADE_CONTROLLER = "cascade_controller"
# quadrotor_controller "integral", and a user's own (systems/strategies.py).
INTEGRAL_CONTROLLER = "integral_controller"
QUADROTOR_CONTROLLER = "quadrotor_controller"
# The rotor model (scenario.rotors.model: limited), between controller and quadrotor.
ROTORS = "rotors"
# The rotors' commands after their limits, mixed: the thrust the estimator is given.
MOTOR_COMMANDS = "motor_commands"
# The arm motors' torque-speed limits (arm_motor_model: torque_speed).
JOINT_MOTOR_LIMITS = "joint_motor_limits"
RALLY_POINT = "rally_point"
WIND = "wind"
# The air model (scenario.air with drag): air velocity source, drag, force sum.
AIR_VELOCITY = "air_velocity"
AERODYNAMIC_DRAG = "aerodynamic_drag"
EXTERNAL_FORCES = "external_forces"
# With a gripper, the sum of the others, without its pull (the logged force).
DISTURBANCE_FORCES = "disturbance_forces"
# With gusts or turbulence, air_velocity is an Adder of the mean and these.
MEAN_AIR_VELOCITY = "mean_air_velocity"
WIND_GUSTS = "wind_gusts"
# The Dryden turbulence: white noise (RandomSource) into the shaping filters.
TURBULENCE_NOISE = "turbulence_noise"
DRYDEN_TURBULENCE = "dryden_turbulence"
# The carrier manoeuvres' fictitious forces (model/carrier.py): on the
# quadrotor, on the arm's links, and the change of the air's velocity.
CARRIER_INERTIAL_FORCE = "carrier_inertial_force"
ARM_CARRIER_FORCES = "arm_carrier_forces"
# The sum of the generalized forces applied to the arm (carrier, grasp).
ARM_APPLIED_FORCES = "arm_applied_forces"
# The gripper (grasp.model: spring_damper).
GRASP = "grasp"
# Once held: the thrust's ramp to idle, the arm's move to the stow pose, and
# the cancelling of the grasp's pull in the arm's command.
THRUST_TO_IDLE = "thrust_to_idle"
STOW = "stow"
GRASP_COMPENSATION = "grasp_compensation"
ARM_TORQUE_FEEDFORWARD = "arm_torque_feedforward"
CARRIER_AIR_VELOCITY_CHANGE = "carrier_air_velocity_change"
# MakeRecoveryDiagram(export_inputs=True): external_force as zero while unconnected.
EXTERNAL_FORCE_INPUT = "external_force_input"
# The sensors (sensing.model: estimated) and the Kalman filter.
SENSOR_CLOCK = "sensor_clock"
# The fused build's sensors (sensors.AddFusedSensors): all readings in one system.
SENSOR_READINGS = "sensor_readings"
SENSOR_SIGMAS = "sensor_noise_sigmas"
SATELLITE_SENSOR = "satellite_sensor"
VISION_SENSOR = "vision_sensor"
INERTIAL_SENSOR = "inertial_sensor"
ESTIMATOR = "estimator"
# What the controllers see with estimated sensing: the inertial sensor's
# attitude and rates with the filter's position and velocity.
SEEN_STATE_INPUTS = "seen_state_inputs"
SEEN_STATE = "seen_state"
# With exact sensing, the estimate output: the true p and v.
EXACT_ESTIMATE = "exact_estimate"
ARM_PLANT = "arm_plant"
IK_PLANNER = "ik_planner"
# arm_planner "predictive", and a user's own (systems/strategies.py).
INTERCEPT_PLANNER = "intercept_planner"
ARM_PLANNER = "arm_planner"
PD_GRAVITY_CONTROLLER = "pd_gravity_controller"
CAPTURE_MONITOR = "capture_monitor"
OUTCOME_MONITOR = "outcome_monitor"
SCENE_GRAPH = "scene_graph"
# The fused build (systems/fused.py): its few systems.
FUSED_PARAMETERS = "parameters"
QUADROTOR_DYNAMICS = "quadrotor_dynamics"
OBSERVATIONS = "observations"
OBSERVATION_OUTPUTS = "observation_outputs"
# With the Jacobian's rates, the IK's further stages.
IK_INVERSE = "ik_inverse"
IK_JACOBIAN = "ik_jacobian"
IK_DAMPED_SOLVE = "ik_damped_solve"
# The monitor's events' signed distances and the IK's target (fused build).
EVENT_DISTANCES = "event_distances"
EVENT_DISTANCES_OUTPUTS = "event_distances_outputs"
ARM_COMMAND = "arm_command"
MONITOR = "monitor"
QUADROTOR_DYNAMICS_OUTPUTS = "quadrotor_dynamics_outputs"
QUADROTOR_COMMAND = "quadrotor_command"
# The integral controller's integrated error xi (quadrotor_controller: integral).
CONTROLLER_STATE = "controller_state"
# The rotors (rotors.model: limited): the allocation's stages and the lag.
ALLOCATION = "allocation"
ALLOCATION_COLLECTIVE = "allocation_collective"
ROTOR_LAG = "rotor_lag"
ARM_PLANNED = "arm_planned"
GRASP_FORCES = "grasp_forces"
ARM_ACTUATION = "arm_actuation"
ARM_ACTUATION_OUTPUTS = "arm_actuation_outputs"
