"""The named layouts of every vector the recovery system passes around.

One definition each, as Drake's ``namedview`` (pydrake.common.containers): a
view gives ``x.z`` and ``x.phi`` instead of ``x[8]`` and ``x[0]``, on a vector
of any scalar type (float, AutoDiffXd, Expression) and, for a log whose rows are
the fields, on whole time series (``QuadrotorState(log.T).z``).  Port sizes,
trajectory.csv's columns and the analysis's state names all come from here.

Blocks of a layout (the quadrotor's position, say) are named slices made from
the field names by ``field_slice``, so no slice is written by hand elsewhere.
"""

from pydrake.common.containers import namedview

# Appendix 1 (eq 10): x = [phi theta psi p q r x y z xdot ydot zdot] in the
# carrier's NED frame N: ZYX Euler angles (rad), body rates (rad/s), position (m)
# and velocity (m/s) of the centre of mass.
QuadrotorState = namedview(
    "QuadrotorState", ("phi", "theta", "psi", "p", "q", "r", "x", "y", "z", "vx", "vy", "vz")
)
# Appendix 1's input u = [F tau_x tau_y tau_z]: thrust (N) and body torques (N m).
QuadrotorInput = namedview("QuadrotorInput", ("F", "tau_x", "tau_y", "tau_z"))
# The cascade controller's target (eqs 13a, 14a): position and velocity in N.
QuadrotorTarget = namedview("QuadrotorTarget", ("x", "y", "z", "vx", "vy", "vz"))
# The arm plant's state [q, v] (MultibodyPlant order): joint angles (rad), rates (rad/s).
ArmState = namedview("ArmState", ("q1", "q2", "q3", "w1", "w2", "w3"))
# The arm's joint angles alone (rad), e.g. arm_initial_positions_rad.
JointAngles = namedview("JointAngles", ("q1", "q2", "q3"))
# The arm tip T in N (m) and the joint torques (N m).
TipPosition = namedview("TipPosition", ("tip_x", "tip_y", "tip_z"))
JointTorque = namedview("JointTorque", ("tau1", "tau2", "tau3"))
# The commands before the actuator limits: the cascade controller's
# [F, tau_x, tau_y, tau_z] and eq (11)'s joint torques.
ThrustCommand = namedview("ThrustCommand", ("F_cmd", "tau_x_cmd", "tau_y_cmd", "tau_z_cmd"))
JointTorqueCommand = namedview("JointTorqueCommand", ("tau1_cmd", "tau2_cmd", "tau3_cmd"))
# The air's velocity through N and the total external force on the quadrotor.
AirVelocity = namedview("AirVelocity", ("v_air_x", "v_air_y", "v_air_z"))
ExternalForce = namedview("ExternalForce", ("f_ext_x", "f_ext_y", "f_ext_z"))
# The estimator's output (systems/estimator.py): position, velocity and
# acceleration bias in N, and their standard deviations.
Estimate = namedview(
    "Estimate",
    tuple(f"{name}_est" for name in ("x", "y", "z", "vx", "vy", "vz", "bx", "by", "bz"))
    + tuple(f"sigma_{name}" for name in ("x", "y", "z", "vx", "vy", "vz", "bx", "by", "bz")),
)
# The position measurements as the estimator receives them (systems/sensors.py):
# the value in N (m), the time it was taken (s) and whether it is valid (0 or 1).
SatelliteMeasurement = namedview(
    "SatelliteMeasurement", ("sat_x", "sat_y", "sat_z", "sat_time", "sat_valid")
)
VisionMeasurement = namedview(
    "VisionMeasurement", ("vis_x", "vis_y", "vis_z", "vis_time", "vis_valid")
)
# The gripper's force on the quadrotor in N (systems/grasp.py); the arm gets
# its opposite.
GraspForce = namedview("GraspForce", ("f_grasp_x", "f_grasp_y", "f_grasp_z"))
# A once-only event latched in discrete state (systems/event_latch.py):
# fired (0 or 1) and the time it fired (s, NaN before).
EventState = namedview("EventState", ("fired", "time"))
# The run's outcome so far (systems/outcome.py): its code, the time it came
# about (s) and, for a divergence, the reason's index (NaN otherwise).
OutcomeState = namedview("OutcomeState", ("code", "time", "reason"))
# A point or free vector in 3-D.
Vector3 = namedview("Vector3", ("x", "y", "z"))


def size(view) -> int:
    """The number of fields of a namedview class."""
    return len(view.get_fields())


def field_slice(view, first: str, last: str) -> slice:
    """The slice of a namedview's fields from ``first`` to ``last`` inclusive."""
    fields = view.get_fields()
    return slice(fields.index(first), fields.index(last) + 1)


QUADROTOR_STATE_SIZE = size(QuadrotorState)
VECTOR3_SIZE = size(Vector3)
QUADROTOR_INPUT_SIZE = size(QuadrotorInput)
QUADROTOR_TARGET_SIZE = size(QuadrotorTarget)
ARM_STATE_SIZE = size(ArmState)
EVENT_STATE_SIZE = size(EventState)
ARM_JOINT_COUNT = size(JointTorque)

# Blocks of the quadrotor state.
EULER_ANGLES = field_slice(QuadrotorState, "phi", "psi")
BODY_RATES = field_slice(QuadrotorState, "p", "r")
POSITION = field_slice(QuadrotorState, "x", "z")
VELOCITY = field_slice(QuadrotorState, "vx", "vz")
# Blocks of the arm state and of the target.
JOINT_ANGLES = field_slice(ArmState, "q1", "q3")
JOINT_RATES = field_slice(ArmState, "w1", "w3")
TARGET_POSITION = field_slice(QuadrotorTarget, "x", "z")
TARGET_VELOCITY = field_slice(QuadrotorTarget, "vx", "vz")
