# The simulation of Jiang et al. 2019, section 4.1.  Positions and velocities
# are in the carrier's NED frame N (recovery_drake/model/frames.py).
duration_s: 15.0
quadrotor:
  mass_kg: 1.64
  arm_length_m: 0.4
  Ixx_kg_m2: 0.044
  Iyy_kg_m2: 0.044
  Izz_kg_m2: 0.088
  Jr_kg_m2: 9.0e-5
quadrotor_initial_state:
  euler_angles_rad: [0.5, 0.5, 0.0]
  body_rates_rad_per_s: [0.0, 0.0, 0.0]
  position_m: [2.657, 2.0, 3.0]
  velocity_m_per_s: [0.0, 0.0, 0.0]
rally_point_m: [0.5, 0.5, 0.5]
rally_velocity_m_per_s: [0.0, 0.0, 0.0]
cascade_gains:
  K_z: [3.1623, 4.0404]
  K_xy: [0.25, 0.4195]
  K_tau_roll: [12.2474, 4.5911]
  K_tau_pitch: [12.2474, 4.5911]
  K_tau_yaw: [37.4166, 14.3731]
  min_cos_tilt: 0.1
# Appendix 1 and eqs 14-15 as printed.  "rigid_body" selects the physical signs.
horizontal_model: as_printed
# X_NA: the arm hangs beneath the carrier, its base frame on N (link 1 down).
arm_mount:
  translation: [0.0, 0.0, 0.0]
  rotation: !Rpy { deg: [0.0, 0.0, 0.0] }
arm_initial_positions_rad: [0.0, 0.0, 0.0]
arm_initial_velocities_rad_per_s: [0.0, 0.0, 0.0]
arm_gains:
  kp: [20.0, 40.0, 20.0]
  kd: [6.0, 15.0, 6.0]
elbow_branch: positive
joint_velocity_reference: zero
# The strategy (not a choice the paper makes): its planner, Appendix 3's IK of
# the quadrotor's current position once in reach, and its cascade controller.
# "predictive" and "integral" are the package's better ones (README, Strategies).
arm_planner: paper
quadrotor_controller: cascade
# The predictive planner's parameters (systems/intercept_planner.py), used with
# arm_planner: predictive.
predictive_planner:
  reference_period_s: 0.005
  planning_period_s: 0.05
  horizon_s: 4.0
  lead_s: 0.5
  converge_s: 1.5
  reach_margin_m: 0.02
  freeze_s: 0.3
  speed_limit_fraction: 0.5
  torque_limit_fraction: 0.5
# The integral controller's LQR weights and anti-windup (model/integral_law.py),
# used with quadrotor_controller: integral.
integral_controller:
  Q_xy: [0.01, 0.06, 0.1]
  Q_z: [2.0, 10.0, 2.0]
  anti_windup_band_m: 0.5
  anti_windup_speed_m_per_s: 0.3
  approach_limit_m: 2.0
capture_radius_m: 0.05
wind_force_N: [0.0, 0.0, 0.0]
# The air (not in the paper): wind and carrier velocity over the ground in N's
# axes, and linear rotor drag; all zero, so the diagram holds no air model.
air:
  mean_wind_m_per_s: [0.0, 0.0, 0.0]
  carrier_velocity_m_per_s: [0.0, 0.0, 0.0]
  rotor_drag_per_s: [0.0, 0.0, 0.0]
  gusts: []
  turbulence:
    intensity: none
    altitude_m: 30.0
    sigma_m_per_s: []
    scale_length_m: []
    noise_sample_period_s: 0.01
random_seed: 0
# The carrier's manoeuvres (not in the paper): none, it flies at constant velocity.
carrier_manoeuvres: []
# The gripper (not in the paper): none, assumption 8's capture is a distance.
grasp: {model: none, stiffness_N_per_m: 500.0, damping_N_s_per_m: 40.0, max_force_N: 40.0,
  max_capture_speed_m_per_s: 0.5, confirmation_s: 0.5, thrust_ramp_s: 1.0,
  idle_thrust_fraction: 0.1, stow_s: 3.0, stow_positions_rad: [0.0, -0.5, 1.6]}
# What the controllers see (not in the paper): "exact", the true state.  The
# sensors and the estimator below are used with model: estimated.
sensing:
  model: exact
  satellite: {grade: standard, rate_hz: 10.0, latency_s: 0.1}
  vision: {rate_hz: 30.0, sigma_m: 0.005, range_m: 1.5, latency_s: 0.0333333333333333}
  inertial: {rate_hz: 200.0, sigma_attitude_rad: 0.005, sigma_rate_rad_per_s: 0.01, latency_s: 0.005}
  estimator: {rate_hz: 100.0, acceleration_noise: 0.05, bias_noise: 0.01, initial_sigma: [1.0, 0.5, 1.0]}
# The rotors and the arm's motors (not in the paper): "ideal" applies the
# controller's [F, tau] as commanded; "effort_limit" is the URDF's 150 N m.
rotors:
  model: ideal
  max_thrust_per_rotor_N: 8.04
  yaw_torque_per_thrust_m: 0.016
  motor_time_constant_s: 0.03
arm_motor_model: effort_limit
settle_tolerance_m: 0.01
log_period_s: 0.01
# The hot-path systems: "fused" (a run's diagram in a few C++
# SymbolicVectorSystems traced from the model functions, systems/fused.py),
# "compiled" (one SymbolicVectorSystem per named system) or "python" (the
# readable TemplateSystems); the same run.
systems: fused
simulator_config:
  integration_scheme: runge_kutta3
  max_step_size: 0.01
  accuracy: 1.0e-5
  use_error_control: true
  target_realtime_rate: 0.0
  publish_every_time_step: false
