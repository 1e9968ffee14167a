# The realistic scenario (realistic.yaml: wind, turbulence, a cruising and
# climbing carrier, rotor and motor limits, estimated state, a gripper) over
# the disturbances and sensor errors it might meet: the turbulence's
# intensity (MIL-F-8785C light or moderate), the mean wind's speed and
# direction (its north and east components, around realistic's (2, 1) m/s),
# the camera's noise and the satellite fix's latency.  Each sample also draws
# its own random_seed, so its turbulence and sensor noise differ too.
# A sample takes about 6 s here (a gripper's run goes the whole 15 s): 200
# samples take some 10 minutes on two cores.
#   recovery-drake sweep --spec realistic_disturbances --output results/realistic_disturbances
base: realistic
samples: 200
seed: 2026
parameters:
  - {path: "air.turbulence.intensity", distribution: choice, values: ["light", "moderate"]}
  - {path: "air.mean_wind_m_per_s[0]", distribution: uniform, low: 0.5, high: 3.5}
  - {path: "air.mean_wind_m_per_s[1]", distribution: uniform, low: -0.5, high: 2.5}
  - {path: "sensing.vision.sigma_m", distribution: log_uniform, low: 0.002, high: 0.02}
  - {path: "sensing.satellite.latency_s", distribution: choice, values: ["0.0", "0.1", "0.2", "0.3"]}
