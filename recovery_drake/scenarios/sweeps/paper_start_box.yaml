# The paper's recovery (paper.yaml) from anywhere in a 2 m box around its
# start (2.657, 2.0, 3.0) m, tilted up to 1 rad (57 deg) in roll and pitch (the paper
# starts at 0.5 rad in each) and at any heading: how often does the arm
# catch the quadrotor, and from where does it fail?
#   recovery-drake sweep --spec paper_start_box --output results/paper_start_box
base: paper
samples: 1000
seed: 2019
parameters:
  - {path: "quadrotor_initial_state.position_m[0]", distribution: uniform, low: 1.657, high: 3.657}
  - {path: "quadrotor_initial_state.position_m[1]", distribution: uniform, low: 1.0, high: 3.0}
  - {path: "quadrotor_initial_state.position_m[2]", distribution: uniform, low: 2.0, high: 4.0}
  - {path: "quadrotor_initial_state.euler_angles_rad[0]", distribution: uniform, low: -1.0, high: 1.0}
  - {path: "quadrotor_initial_state.euler_angles_rad[1]", distribution: uniform, low: -1.0, high: 1.0}
  - {path: "quadrotor_initial_state.euler_angles_rad[2]", distribution: uniform, low: -3.14159, high: 3.14159}
