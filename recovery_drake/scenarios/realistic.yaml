# The paper's recovery (section 4.1) in a real world: every field not set here
# is the paper's (recovery_drake/scenarios/paper.yaml).  Positions and vectors
# are along the carrier's NED frame N.  The values are assumptions of a
# plausible flight, each with its source or reasoning.
#
# The carrier, a large multirotor, cruises north at 5 m/s through a 2.2 m/s
# breeze from the south-west: the air streams through N at (-3, 1, 0) m/s.
air:
  mean_wind_m_per_s: [2.0, 1.0, 0.0]
  carrier_velocity_m_per_s: [5.0, 0.0, 0.0]
  # Linear rotor drag, mass-normalised (1/s): Faessler, Franchi, Scaramuzza,
  # RA-L 2018 identified about 0.3 to 0.6 along x and y, far less along z.
  rotor_drag_per_s: [0.35, 0.35, 0.1]
  # A lateral 1-cosine gust (MIL-F-8785C 3.7.3) meeting the carrier at 4 s:
  # 1.5 m/s built up over 10 m, 3.2 s at the 3.16 m/s airspeed.
  gusts:
    - {start_s: 4.0, length_m: 10.0, amplitude_m_per_s: 1.5, direction: [0.0, 1.0, 0.0]}
  # Light Dryden turbulence (MIL-F-8785C, W20 = 15 kt) at 30 m above ground:
  # sigma_u = sigma_v = 1.33 m/s, sigma_w = 0.77 m/s, L_u = L_v = 152 m, L_w = 30 m.
  turbulence:
    intensity: light
    altitude_m: 30.0
    noise_sample_period_s: 0.01
random_seed: 1
# The physical horizontal signs (quadrotor_dynamics): the printed Appendix 1
# mirrors the horizontal coupling, which with drag flips the sign of the
# vertical effect of uneven drag (down as printed, up on the rigid body, the
# physical answer).  Only the paper's own reproduction flies "as_printed".
horizontal_model: rigid_body
# The headwind pushes the quadrotor downwind by d v / (g K_xy_p) (the cascade
# law has no integral action): 0.44 m.  The rally point is set upwind so that
# the quadrotor hovers at about (0.38, 0.54, 0.53), 0.66 m from the shoulder.
rally_point_m: [0.8, 0.4, 0.5]
# The carrier climbs 1.5 m/s over 2 s from 7 s (a 1-cosine bump, model/carrier.py).
carrier_manoeuvres:
  - {start_s: 7.0, duration_s: 2.0, peak_acceleration_m_per_s2: [0.0, 0.0, -1.5]}
# Four rotors, thrust-to-weight 2 (8.04 N each for 1.64 kg), 10-inch propellers
# (yaw torque 0.016 m per newton), a 30 ms motor lag (model/actuators.py).
rotors:
  model: limited
  max_thrust_per_rotor_N: 8.04
  yaw_torque_per_thrust_m: 0.016
  motor_time_constant_s: 0.03
# The joint motors' torque-speed curve: 150 N m at rest, 10 rad/s no-load (URDF).
arm_motor_model: torque_speed
# The controllers act on measurements (systems/sensors.py, systems/estimator.py):
# satellite positioning relative to the carrier at RTK grade (sigma 2 cm
# horizontal, 3 cm vertical: a moving-baseline RTK receiver pair, as ship-deck
# landing systems use; the standard grade's 0.3 m is too coarse for a 5 cm
# catch), 10 Hz with 0.1 s latency; the shoulder camera within 1.5 m (5 mm,
# 30 Hz); the inertial unit at 200 Hz with 5 ms latency.
sensing:
  model: estimated
  satellite: {grade: rtk, rate_hz: 10.0, latency_s: 0.1}
# The gripper (model/grasp.py): a soft catch below 0.5 m/s, a 500 N/m, 40 N s/m
# spring-damper that breaks past 40 N; held 0.5 s, the quadrotor idles and the
# arm stows it.
grasp: {model: spring_damper}
# The integrator: a fixed step on the sensors' grid.  The paper's runge_kutta3
# at 1e-5 needs ~2 ms steps here (the rotors' 30 ms lag after every 200 Hz
# command change), 18000 steps; the inertial unit's 200 Hz samples end a step
# every 5 ms anyway, so third-order steps of exactly 5 ms (3 evaluations each)
# meet the events: the 200, 100 and 10 Hz samples fall on the grid, the 30 Hz
# camera's shorten the step they fall in.  Against runge_kutta5 at 1e-10 it
# gives the same outcome on every sample of the shipped sweeps, with entry and
# capture within 2 ms (benchmarks/accuracy.py, README "Speed").  The witness
# functions still isolate the entry and the capture to `accuracy`.
simulator_config:
  integration_scheme: runge_kutta3
  max_step_size: 0.005
  use_error_control: false
