"""The Scenario dataclasses: everything one run needs, and their YAML form.

Every default is the paper's value (section 4.1), so ``Scenario()`` is the
paper scenario; ``recovery_drake/scenarios/paper.yaml`` spells the same numbers
out and tests/test_scenario.py holds the two equal.  A Scenario pickles through
its YAML form (Drake's ``Transform`` and ``SimulatorConfig`` do not pickle), so
process pools and Dask can ship it, and it compares by value.
"""

import copy
import dataclasses
import difflib
from dataclasses import dataclass, field, fields
from typing import List

import numpy as np
from pydrake.common.schema import Rotation, Transform
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import SimulatorConfig

from recovery_drake.model.state import (
    BODY_RATES,
    EULER_ANGLES,
    POSITION,
    QUADROTOR_STATE_SIZE,
    VELOCITY,
)


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or is not physically meaningful."""


class FieldsOnly:
    """A dataclass whose instances take only their fields: setting any other
    attribute (``scenario.rally_point = ...``, a misspelt field) raises
    AttributeError naming it, as the YAML loader refuses an unknown key."""

    __slots__ = ()

    def __setattr__(self, name, value):
        known = self.__dataclass_fields__
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise AttributeError(f"{type(self).__name__} has no field {name!r}{hint}")
        object.__setattr__(self, name, value)


@dataclass
class QuadrotorParameters(FieldsOnly):
    """Section 4.1's quadrotor (m, l, I, Jr)."""

    mass_kg: float = 1.64
    arm_length_m: float = 0.4
    Ixx_kg_m2: float = 0.044
    Iyy_kg_m2: float = 0.044
    Izz_kg_m2: float = 0.088
    Jr_kg_m2: float = 90e-6


@dataclass
class Gust(FieldsOnly):
    """A discrete gust of MIL-F-8785C's 1-cosine shape (model/aerodynamics.py)."""

    # When the carrier meets the gust (s).
    start_s: float = 0.0
    # d_m: the distance over which the gust builds up (m), flown at the
    # carrier's airspeed |mean_wind - carrier_velocity|.
    length_m: float = 10.0
    # V_m: the gust's speed once built up (m/s).
    amplitude_m_per_s: float = 1.0
    # The direction the gust's air moves, along N's axes (normalised).
    direction: List[float] = field(default_factory=lambda: [1.0, 0.0, 0.0])


# The choices of Turbulence.intensity: none, MIL-F-8785C's three low-altitude
# intensities (model/turbulence.py), or sigma and scale length given directly.
TURBULENCE_INTENSITIES = ("none", "light", "moderate", "severe", "custom")


@dataclass
class Turbulence(FieldsOnly):
    """Continuous Dryden turbulence of MIL-F-8785C (model/turbulence.py)."""

    # TURBULENCE_INTENSITIES: "none" (no turbulence), "light", "moderate" or
    # "severe" (W20 = 15, 30, 45 kt; sigma and scale lengths from altitude_m),
    # or "custom" (sigma_m_per_s and scale_length_m below).
    intensity: str = "none"
    # The height above ground for the low-altitude model (m), 3.048 to 304.8.
    altitude_m: float = 30.0
    # With "custom" only: sigma_u, sigma_v, sigma_w (m/s) and L_u, L_v, L_w (m).
    sigma_m_per_s: List[float] = field(default_factory=list)
    scale_length_m: List[float] = field(default_factory=list)
    # The white noise's sample period (s): it must be short against the
    # filters' time constants L / V (validation asks for ten times shorter).
    noise_sample_period_s: float = 0.01

    def is_on(self) -> bool:
        return self.intensity != "none"


@dataclass
class AirParameters(FieldsOnly):
    """The air the quadrotor flies in (model/aerodynamics.py); not in the paper.

    All zero (the paper): no drag and no air model in the diagram.  Vectors
    are along the carrier frame N's axes (north, east, down).
    """

    # The wind: the air's velocity over the ground (m/s).
    mean_wind_m_per_s: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # The carrier's velocity over the ground (m/s); the air moves through N at
    # mean_wind - carrier_velocity.
    carrier_velocity_m_per_s: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Linear rotor drag, mass-normalised, along the body axes x, y, z (1/s):
    # Faessler, Franchi, Scaramuzza, RA-L 2018.  Zero: no drag.
    rotor_drag_per_s: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Discrete 1-cosine gusts (MIL-F-8785C), added to the air's velocity.
    gusts: List[Gust] = field(default_factory=list)
    # Continuous Dryden turbulence, added to the air's velocity.
    turbulence: Turbulence = field(default_factory=Turbulence)

    def airspeed(self) -> float:
        """The carrier's speed through the air, |mean_wind - carrier_velocity| (m/s)."""
        relative = np.subtract(self.mean_wind_m_per_s, self.carrier_velocity_m_per_s)
        return float(np.linalg.norm(relative))

    def has_drag(self) -> bool:
        """Whether the diagram holds the drag model (any coefficient non-zero)."""
        return any(value != 0.0 for value in self.rotor_drag_per_s)


@dataclass
class CarrierManoeuvre(FieldsOnly):
    """A smooth bump of the carrier's acceleration (model/carrier.py); not in the paper.

    ``a_C = peak (1 - cos(2 pi (t - start) / duration)) / 2`` over the
    manoeuvre: the carrier's velocity changes by ``peak * duration / 2``.
    """

    start_s: float = 0.0
    duration_s: float = 2.0
    # The peak acceleration along N's axes (m/s^2); a climb is negative z.
    peak_acceleration_m_per_s2: List[float] = field(default_factory=lambda: [0.0, 0.0, -1.0])


# The choices of SensingParameters.model and SatelliteSensor.grade.
SENSING_MODELS = ("exact", "estimated")
SATELLITE_GRADES = {
    # sigma horizontal, vertical (m) of the quadrotor's position relative to
    # the carrier: code-phase GNSS (both receivers' errors), and RTK.
    "standard": (0.3, 0.5),
    "rtk": (0.02, 0.03),
}


@dataclass
class SatelliteSensor(FieldsOnly):
    """Satellite positioning of the quadrotor relative to the carrier (systems/sensors.py)."""

    # SATELLITE_GRADES: "standard" (sigma 0.3 m horizontal, 0.5 m vertical) or
    # "rtk" (0.02 m, 0.03 m).
    grade: str = "standard"
    rate_hz: float = 10.0
    # A whole number of sample periods (s).
    latency_s: float = 0.1


@dataclass
class VisionSensor(FieldsOnly):
    """A camera at the arm's shoulder measuring the quadrotor's position."""

    rate_hz: float = 30.0
    sigma_m: float = 0.005
    # It sees the quadrotor only within this distance of the shoulder (m).
    range_m: float = 1.5
    # A whole number of sample periods (s).
    latency_s: float = 0.0333333333333333


@dataclass
class InertialSensor(FieldsOnly):
    """The quadrotor's attitude and body rates, as its flight controller measures them."""

    rate_hz: float = 200.0
    sigma_attitude_rad: float = 0.005
    sigma_rate_rad_per_s: float = 0.01
    # A whole number of sample periods (s).
    latency_s: float = 0.005


@dataclass
class EstimatorParameters(FieldsOnly):
    """The translational Kalman filter (model/estimation.py)."""

    rate_hz: float = 100.0
    # q_a: the white acceleration noise's density ((m/s^2)^2 / Hz): what the
    # thrust-and-attitude model misses from step to step.
    acceleration_noise: float = 0.05
    # q_b: the random-walk bias's density ((m/s^3)^2 / Hz): how fast the
    # unmodelled forces (drag, wind, the carrier's manoeuvres) change.
    bias_noise: float = 0.01
    # The initial estimate's standard deviations: position (m), velocity
    # (m/s), bias (m/s^2); the filter starts at the first satellite fix.
    initial_sigma: List[float] = field(default_factory=lambda: [1.0, 0.5, 1.0])


@dataclass
class SensingParameters(FieldsOnly):
    """What the controllers and the planner see (systems/sensors.py); not in the paper."""

    # SENSING_MODELS: "exact" (the paper: the true state) or "estimated" (the
    # sensors below, and the Kalman filter's position and velocity).
    model: str = "exact"
    satellite: SatelliteSensor = field(default_factory=SatelliteSensor)
    vision: VisionSensor = field(default_factory=VisionSensor)
    inertial: InertialSensor = field(default_factory=InertialSensor)
    estimator: EstimatorParameters = field(default_factory=EstimatorParameters)

    def is_estimated(self) -> bool:
        return self.model == "estimated"


# The choices of GraspParameters.model.
GRASP_MODELS = ("none", "spring_damper")


@dataclass
class GraspParameters(FieldsOnly):
    """The gripper that holds the quadrotor once captured (model/grasp.py); not in the paper."""

    # GRASP_MODELS: "none" (the paper: assumption 8's capture is a distance,
    # nothing holds the quadrotor after it) or "spring_damper" (the gripper
    # closes at the capture; the run ends "held" or "lost").
    model: str = "none"
    # k and c: closing at the capture radius (5 cm) it pulls with k r = 25 N;
    # c gives a damping ratio of 0.7 for the paper's 1.64 kg.
    stiffness_N_per_m: float = 500.0
    damping_N_s_per_m: float = 40.0
    # Past this force the grasp breaks (N); more than k r, or it breaks as it closes.
    max_force_N: float = 40.0
    # A soft catch: the gripper closes only when the tip is within
    # capture_radius_m and the relative speed is below this (m/s).
    max_capture_speed_m_per_s: float = 0.5
    # After the capture and this confirmation time (s) the quadrotor ramps
    # its thrust to idle over thrust_ramp_s, and the arm carries it to the
    # stow pose over stow_s (model/grasp.py).
    confirmation_s: float = 0.5
    thrust_ramp_s: float = 1.0
    # Idle: this fraction of the hover thrust m g, and no torques.
    idle_thrust_fraction: float = 0.1
    stow_s: float = 3.0
    # The arm's joint angles when stowed (rad): the tip 0.7 m below the carrier.
    stow_positions_rad: List[float] = field(default_factory=lambda: [0.0, -0.5, 1.6])

    def is_on(self) -> bool:
        return self.model != "none"


# The choices of RotorParameters.model.
ROTOR_MODELS = ("ideal", "limited")
# The choices of Scenario.arm_motor_model.
ARM_MOTOR_MODELS = ("effort_limit", "torque_speed")


@dataclass
class RotorParameters(FieldsOnly):
    """The quadrotor's four rotors (model/actuators.py); not in the paper."""

    # ROTOR_MODELS: "ideal" (the paper: [F, tau_x, tau_y, tau_z] act as the
    # cascade controller commands them; the numbers below are not used) or
    # "limited" (the "+" mixing of arm_length_m and the yaw coefficient, each
    # rotor's thrust limited to [0, max_thrust_per_rotor_N], a motor lag).
    model: str = "ideal"
    # Each rotor's largest thrust (N): the default, 8.04 N, is a
    # thrust-to-weight ratio of 2 for the paper's 1.64 kg (an assumption).
    max_thrust_per_rotor_N: float = 8.04
    # k = c_Q / c_T: the yaw reaction torque per newton of thrust (m); about
    # 0.016 m for 10-inch propellers (an assumption).
    yaw_torque_per_thrust_m: float = 0.016
    # tau_m: the first-order lag of each rotor's thrust (s), an assumption.
    motor_time_constant_s: float = 0.03

    def is_limited(self) -> bool:
        return self.model == "limited"


@dataclass
class QuadrotorInitialState(FieldsOnly):
    """Section 4.1's initial state, in the carrier's NED frame N."""

    euler_angles_rad: List[float] = field(default_factory=lambda: [0.5, 0.5, 0.0])
    body_rates_rad_per_s: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    position_m: List[float] = field(default_factory=lambda: [2.657, 2.0, 3.0])
    velocity_m_per_s: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def to_vector(self) -> np.ndarray:
        """Returns the 12-state [phi theta psi p q r x y z xdot ydot zdot]."""
        x = np.zeros(QUADROTOR_STATE_SIZE)
        x[EULER_ANGLES] = self.euler_angles_rad
        x[BODY_RATES] = self.body_rates_rad_per_s
        x[POSITION] = self.position_m
        x[VELOCITY] = self.velocity_m_per_s
        return x


@dataclass
class CascadeGains(FieldsOnly):
    """Section 4.1's quadrotor gains: each row is [proportional, derivative]."""

    K_z: List[float] = field(default_factory=lambda: [3.1623, 4.0404])
    K_xy: List[float] = field(default_factory=lambda: [0.25, 0.4195])
    K_tau_roll: List[float] = field(default_factory=lambda: [12.2474, 4.5911])
    K_tau_pitch: List[float] = field(default_factory=lambda: [12.2474, 4.5911])
    K_tau_yaw: List[float] = field(default_factory=lambda: [37.4166, 14.3731])
    # The thrust guard of eq (13b): cos(phi) cos(theta) is floored at this
    # value (model/cascade_law.py); past it the thrust stops growing and the
    # altitude is not held, which is no divergence by itself.
    min_cos_tilt: float = 0.1


@dataclass
class ArmGains(FieldsOnly):
    """Section 4.1's K_arm, split into its diagonal Kp and Kd."""

    kp: List[float] = field(default_factory=lambda: [20.0, 40.0, 20.0])
    kd: List[float] = field(default_factory=lambda: [6.0, 15.0, 6.0])


@dataclass
class IntegralControllerDesign(FieldsOnly):
    """The LQR weights of quadrotor_controller "integral" (model/integral_law.py).

    Each is the diagonal of Q on one axis's augmented outer loop
    ``[xi, e, de/dt]`` (integrated error, error, its rate), with R = 1; the
    gains are derived from them (systems/integral_controller.py).  Not in the
    paper.  The defaults put the horizontal loop's slow poles at -0.57 +-
    0.08j rad/s (below the attitude loop's -2.7 rad/s; the paper's slowest is
    -0.77) and the vertical ones at -0.46 and -1.41 +- 1.05j rad/s.
    """

    Q_xy: List[float] = field(default_factory=lambda: [0.01, 0.06, 0.1])
    Q_z: List[float] = field(default_factory=lambda: [2.0, 10.0, 2.0])
    # Conditional integration: the error is integrated at
    # e / (1 + (e/band)^2 + |v|^2/speed^2) (model/integral_law.py).
    anti_windup_band_m: float = 0.5
    anti_windup_speed_m_per_s: float = 0.3
    # The PD terms see the target at most about this far away (m): a distant
    # target is approached at about K_p L / K_d, not flung at (carrot_target).
    approach_limit_m: float = 2.0


@dataclass
class PredictivePlannerParameters(FieldsOnly):
    """arm_planner "predictive" (systems/intercept_planner.py); not in the paper."""

    # How often the reference to eq (11) is computed, and held between (s).
    reference_period_s: float = 0.005
    # How often the intercept is planned again (s): a multiple of the above.
    planning_period_s: float = 0.05
    # How far ahead the quadrotor's path is forecast (s).
    horizon_s: float = 4.0
    # The tip meets the forecast path this far ahead of the quadrotor (s) ...
    lead_s: float = 0.5
    # ... and slides back along it to the quadrotor over this time (s).
    converge_s: float = 1.5
    # The meeting point must be this far inside the reach (m).
    reach_margin_m: float = 0.02
    # Within this time of the meeting the plan is no longer changed (s).
    freeze_s: float = 0.3
    # The plan keeps each joint's speed and torque within these fractions of
    # the URDF's limits (velocity 10 rad/s, effort 150 N m).
    speed_limit_fraction: float = 0.5
    torque_limit_fraction: float = 0.5


# The choices of Scenario.arm_planner and Scenario.quadrotor_controller; a
# user's own is named "package.module:factory" (systems/strategies.py).
ARM_PLANNERS = ("paper", "predictive")
QUADROTOR_CONTROLLERS = ("cascade", "integral")


def _default_simulator_config() -> SimulatorConfig:
    return SimulatorConfig(
        integration_scheme="runge_kutta3",
        max_step_size=0.01,
        accuracy=1e-5,
        use_error_control=True,
        target_realtime_rate=0.0,
        publish_every_time_step=False,
    )


# The choices of Scenario.systems.
SYSTEMS_BACKENDS = ("fused", "compiled", "python")


@dataclass
class Scenario(FieldsOnly):
    """Everything one run needs.  Positions and velocities are in N (NED)."""

    duration_s: float = 15.0
    quadrotor: QuadrotorParameters = field(default_factory=QuadrotorParameters)
    quadrotor_initial_state: QuadrotorInitialState = field(default_factory=QuadrotorInitialState)
    rally_point_m: List[float] = field(default_factory=lambda: [0.5, 0.5, 0.5])
    rally_velocity_m_per_s: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    cascade_gains: CascadeGains = field(default_factory=CascadeGains)
    # "as_printed" (Appendix 1 and eqs 14-15 as printed) or "rigid_body"
    # (physical horizontal signs; see quadrotor_dynamics).
    horizontal_model: str = "as_printed"
    # X_NA, the arm base pose in the carrier's NED frame (model/frames.py).
    arm_mount: Transform = field(default_factory=Transform)
    arm_initial_positions_rad: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    arm_initial_velocities_rad_per_s: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    arm_gains: ArmGains = field(default_factory=ArmGains)
    # "positive" takes q3 >= 0, "negative" q3 <= 0 (ArmKinematics).
    elbow_branch: str = "positive"
    # "zero" (omega_d = 0 in eq 11) or "jacobian" (omega_d = J^-1 v_quad).
    joint_velocity_reference: str = "zero"
    # The strategy (systems/strategies.py): the arm's planner, ARM_PLANNERS
    # ("paper": Appendix 3's IK of the current position, engaged at scope
    # entry; "predictive": an intercept planned on the forecast path) or a
    # user's "module:factory", and the quadrotor's controller,
    # QUADROTOR_CONTROLLERS ("cascade": eqs 13-15; "integral": with integral
    # action) or a user's "module:factory".
    arm_planner: str = "paper"
    quadrotor_controller: str = "cascade"
    predictive_planner: PredictivePlannerParameters = field(
        default_factory=PredictivePlannerParameters
    )
    integral_controller: IntegralControllerDesign = field(default_factory=IntegralControllerDesign)
    # Assumption 8: captured when |p_T - p_quad| < capture_radius_m.
    capture_radius_m: float = 0.05
    # A constant external force on the quadrotor in N (wind); not in the paper.
    wind_force_N: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Wind, carrier velocity and rotor drag (model/aerodynamics.py); not in the paper.
    air: AirParameters = field(default_factory=AirParameters)
    # The carrier's prescribed accelerations (model/carrier.py); none: it flies
    # at the constant air.carrier_velocity_m_per_s, as the paper's does.
    carrier_manoeuvres: List[CarrierManoeuvre] = field(default_factory=list)
    # The gripper; not in the paper.
    grasp: GraspParameters = field(default_factory=GraspParameters)
    # The sensors and the estimator the controllers act on; not in the paper.
    sensing: SensingParameters = field(default_factory=SensingParameters)
    # The rotors between the cascade controller and the quadrotor; not in the paper.
    rotors: RotorParameters = field(default_factory=RotorParameters)
    # ARM_MOTOR_MODELS: "effort_limit" (the URDF's effort limits, which the
    # plant applies) or "torque_speed" (also each motor's torque-speed curve
    # to the URDF's velocity limit, model/actuators.py).
    arm_motor_model: str = "effort_limit"
    # The one seed of every random source in the run (the turbulence's noise
    # and initial state; systems/randomness.py gives each source its stream).
    random_seed: int = 0
    # Tolerance that defines quad_settle_time_s and tip_converged_time_s.
    settle_tolerance_m: float = 0.01
    # Sampling period of trajectory.csv.
    log_period_s: float = 0.01
    simulator_config: SimulatorConfig = field(default_factory=_default_simulator_config)
    # The implementation of the hot-path systems (SYSTEMS_BACKENDS): "fused"
    # (runs build the fused diagram, systems/fused.py: the same equations in
    # a few SymbolicVectorSystems; MakeRecoveryDiagram and the analysis build
    # the compiled named systems), "compiled" (one Drake SymbolicVectorSystem
    # per named system, systems/compiled.py) or "python" (the readable
    # TemplateSystems).  All integrate the same equations.
    systems: str = "fused"

    def __reduce__(self):
        # Drake's Transform and SimulatorConfig do not pickle; the YAML form
        # holds every field exactly (floats are written round-trip).
        return (_scenario_from_yaml, (scenario_to_yaml(self),))

    def __deepcopy__(self, memo):
        # They do deep-copy, field by field: some 20 times faster than the
        # YAML round trip of __reduce__ (each recovery diagram keeps a copy).
        values = {f.name: copy.deepcopy(getattr(self, f.name), memo) for f in fields(self)}
        return dataclasses.replace(self, **values)

    def __eq__(self, other):
        # Drake's Transform and SimulatorConfig compare by identity: compare
        # the YAML forms, which hold every field.
        if not isinstance(other, Scenario):
            return NotImplemented
        return not scenario_differences(self, other)

    __hash__ = None  # mutable


def _scenario_from_yaml(text: str) -> Scenario:
    return yaml_load_typed(schema=Scenario, data=text)


def _with_explicit_mount_rotation(scenario: Scenario) -> Scenario:
    """The scenario with an identity arm_mount rotation written as !Rpy zeros:
    Drake's dumper writes Rotation.Identity as ``{}``, which LoadScenario refuses."""
    mount = scenario.arm_mount
    if not isinstance(getattr(mount, "rotation", None), Rotation) or not isinstance(
        mount.rotation.value, Rotation.Identity
    ):
        return scenario
    rotation = Rotation()
    rotation.value = Rotation.Rpy(deg=[0.0, 0.0, 0.0])
    explicit = Transform(base_frame=mount.base_frame, translation=mount.translation)
    explicit.rotation = rotation
    return dataclasses.replace(scenario, arm_mount=explicit)


def scenario_to_yaml(scenario: Scenario) -> str:
    """The scenario as YAML text that LoadScenario(data=...) reads back.

    Raises:
        ScenarioError: a field holds a value of the wrong type (validate first).
    """
    try:
        return yaml_dump_typed(_with_explicit_mount_rotation(scenario))
    except Exception as error:  # Drake's dumper: TypeError, ValueError, AttributeError.
        from recovery_drake.scenario.validation import validate_scenario

        validate_scenario(scenario)  # names the field where it can
        raise ScenarioError(f"scenario: cannot be written as YAML: {error}") from None


def _pose_matrix(transform: Transform):
    """The 4 x 4 pose of a fixed Transform, or None (random, or NaN angles)."""
    if not transform.IsDeterministic():
        return None
    try:
        return transform.GetDeterministicValue().GetAsMatrix4()
    except RuntimeError:  # a NaN angle: left to validation
        return None


def scenario_differences(a: Scenario, b: Scenario, *, ignore=()) -> list:
    """The top-level fields in which two scenarios differ (by their YAML forms)."""
    differences = []
    for entry in dataclasses.fields(Scenario):
        if entry.name in ignore:
            continue
        left, right = getattr(a, entry.name), getattr(b, entry.name)
        if isinstance(left, Transform) and isinstance(right, Transform):
            # One pose spelt two ways (Rpy, AngleAxis, a matrix) is one pose.
            poses = _pose_matrix(left), _pose_matrix(right)
            if poses[0] is not None and poses[1] is not None:
                if not np.array_equal(*poses):
                    differences.append(entry.name)
                continue
        if isinstance(left, (Transform, SimulatorConfig)):
            left, right = yaml_dump_typed(left), yaml_dump_typed(right)
        if _plain(left) != _plain(right):
            differences.append(entry.name)
    return differences


def _plain(value):
    """A value with its sequences as lists of plain numbers, for comparison: a
    numpy array or a tuple holding the same numbers as a list is the same value."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(item) for item in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
