"""Scenarios: typed dataclasses loaded from YAML with pydrake.common.yaml.

The paper's section 4 ships as ``recovery_drake/scenarios/paper.yaml``; every
default below is also the paper's value, so ``Scenario()`` is the paper
scenario (tests/test_scenario.py holds the two equal).  ``LoadScenario``
rejects unknown keys (Drake's yaml_load_typed does that) and then
``validate_scenario`` checks every number, so a bad file is reported as one
``ScenarioError`` naming the file and the field.  A Scenario built or edited in
Python is validated by every function that runs it, with the same messages.

A Scenario pickles (through its YAML form, since Drake's ``Transform`` and
``SimulatorConfig`` do not), so process pools and Dask can ship it.
"""

import copy
import dataclasses
import math
import typing
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import List

import numpy as np
import yaml
from pydrake.common.schema import Transform
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from recovery_drake.model.arm_kinematics import ELBOW_SIGN, JOINT_VELOCITY_REFERENCES, ArmKinematics
from recovery_drake.model.quadrotor_dynamics import HORIZONTAL_SIGN


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or is not physically meaningful."""


@dataclass
class QuadrotorParameters:
    """Section 4.1's quadrotor (m, l, I, Jr)."""

    mass_kg: float = 1.64
    arm_length_m: float = 0.4
    Ixx_kg_m2: float = 0.044
    Iyy_kg_m2: float = 0.044
    Izz_kg_m2: float = 0.088
    Jr_kg_m2: float = 90e-6


@dataclass
class QuadrotorInitialState:
    """Section 4.1's initial state, in the carrier's NED frame N."""

    euler_angles_rad: List[float] = field(default_factory=lambda: [0.5, 0.5, 0.0])
    body_rates_rad_per_s: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    position_m: List[float] = field(default_factory=lambda: [2.657, 2.0, 3.0])
    velocity_m_per_s: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])

    def to_vector(self) -> np.ndarray:
        """Returns the 12-state [phi theta psi p q r x y z xdot ydot zdot]."""
        return np.concatenate(
            [
                self.euler_angles_rad,
                self.body_rates_rad_per_s,
                self.position_m,
                self.velocity_m_per_s,
            ]
        )


@dataclass
class CascadeGains:
    """Section 4.1's quadrotor gains: each row is [proportional, derivative]."""

    K_z: List[float] = field(default_factory=lambda: [3.1623, 4.0404])
    K_xy: List[float] = field(default_factory=lambda: [0.25, 0.4195])
    K_tau_roll: List[float] = field(default_factory=lambda: [12.2474, 4.5911])
    K_tau_pitch: List[float] = field(default_factory=lambda: [12.2474, 4.5911])
    K_tau_yaw: List[float] = field(default_factory=lambda: [37.4166, 14.3731])
    # The thrust guard of eq (13b): cos(phi) cos(theta) is floored at this
    # value, and a run stops when the attitude passes it (see CascadeController).
    min_cos_tilt: float = 0.1


@dataclass
class ArmGains:
    """Section 4.1's K_arm, split into its diagonal Kp and Kd."""

    kp: List[float] = field(default_factory=lambda: [20.0, 40.0, 20.0])
    kd: List[float] = field(default_factory=lambda: [6.0, 15.0, 6.0])


def _default_simulator_config() -> SimulatorConfig:
    return SimulatorConfig(
        integration_scheme="runge_kutta3",
        max_step_size=0.01,
        accuracy=1e-5,
        use_error_control=True,
        target_realtime_rate=0.0,
        publish_every_time_step=False,
    )


@dataclass
class Scenario:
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
    # Assumption 8: captured when |p_T - p_quad| < capture_radius_m.
    capture_radius_m: float = 0.05
    # A constant external force on the quadrotor in N (wind); not in the paper.
    wind_force_N: List[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    # Tolerance that defines quad_settle_time_s and tip_converged_time_s.
    settle_tolerance_m: float = 0.01
    # Sampling period of trajectory.csv.
    log_period_s: float = 0.01
    simulator_config: SimulatorConfig = field(default_factory=_default_simulator_config)

    def __reduce__(self):
        # Drake's Transform and SimulatorConfig do not pickle; the YAML form
        # holds every field exactly (floats are written round-trip).
        return (_scenario_from_yaml, (scenario_to_yaml(self),))

    def __eq__(self, other):
        # Drake's Transform and SimulatorConfig compare by identity: compare
        # the YAML forms, which hold every field.
        if not isinstance(other, Scenario):
            return NotImplemented
        return not scenario_differences(self, other)

    __hash__ = None  # mutable


def _scenario_from_yaml(text: str) -> Scenario:
    return yaml_load_typed(schema=Scenario, data=text)


def scenario_to_yaml(scenario: Scenario) -> str:
    """The scenario as YAML text that LoadScenario(data=...) reads back.

    Raises:
        ScenarioError: a field holds a value of the wrong type (validate first).
    """
    try:
        return yaml_dump_typed(scenario)
    except Exception as error:  # Drake's dumper: TypeError, ValueError, AttributeError.
        validate_scenario(scenario)  # names the field where it can
        raise ScenarioError(f"scenario: cannot be written as YAML: {error}") from None


PAPER_SCENARIO = "paper"
# Plausibility bounds (SI units) on every number, and on every positive one:
# far beyond the paper's scales, they keep float arithmetic meaningful.
MAX_MAGNITUDE = 1e6
MIN_POSITIVE = 1e-9
_VECTOR3_FIELDS = (
    "rally_point_m",
    "rally_velocity_m_per_s",
    "arm_initial_positions_rad",
    "arm_initial_velocities_rad_per_s",
    "wind_force_N",
    "quadrotor_initial_state.euler_angles_rad",
    "quadrotor_initial_state.body_rates_rad_per_s",
    "quadrotor_initial_state.position_m",
    "quadrotor_initial_state.velocity_m_per_s",
    "arm_gains.kp",
    "arm_gains.kd",
)
_VECTOR2_FIELDS = (
    "cascade_gains.K_z",
    "cascade_gains.K_xy",
    "cascade_gains.K_tau_roll",
    "cascade_gains.K_tau_pitch",
    "cascade_gains.K_tau_yaw",
)
_POSITIVE_FIELDS = (
    "duration_s",
    "quadrotor.mass_kg",
    "quadrotor.arm_length_m",
    "quadrotor.Ixx_kg_m2",
    "quadrotor.Iyy_kg_m2",
    "quadrotor.Izz_kg_m2",
    "capture_radius_m",
    "settle_tolerance_m",
    "log_period_s",
    "simulator_config.max_step_size",
    "simulator_config.accuracy",
)
_NON_NEGATIVE_GAINS = _VECTOR2_FIELDS + ("arm_gains.kp", "arm_gains.kd")
_CHOICES = {
    "horizontal_model": tuple(HORIZONTAL_SIGN),
    "elbow_branch": tuple(ELBOW_SIGN),
    "joint_velocity_reference": JOINT_VELOCITY_REFERENCES,
}


def scenarios_directory() -> Path:
    """The folder of the shipped scenarios (``<name>.yaml``)."""
    return Path(str(resources.files("recovery_drake") / "scenarios"))


def shipped_scenario_names() -> tuple:
    """The names LoadScenario(scenario_name=...) accepts, e.g. ``("paper",)``."""
    return tuple(sorted(path.stem for path in scenarios_directory().glob("*.yaml")))


def shipped_scenario_path(name: str) -> Path:
    """The YAML file of a shipped scenario."""
    if name not in shipped_scenario_names():
        raise ScenarioError(
            f"scenario_name must be one of {list(shipped_scenario_names())}, got {name!r}"
        )
    return scenarios_directory() / f"{name}.yaml"


def paper_scenario_path() -> Path:
    """Returns the path of the shipped paper scenario YAML."""
    return shipped_scenario_path(PAPER_SCENARIO)


def _read_text(path: Path) -> str:
    if path.is_dir():
        raise ScenarioError(f"{path}: is a folder, not a scenario file")
    if not path.is_file():
        raise ScenarioError(f"{path}: scenario file not found")
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise ScenarioError(f"{path}: cannot read scenario: {error}") from None


def _load_layer(text: str, where: str, defaults: Scenario) -> Scenario:
    _check_yaml_types(text, where=where)
    try:
        return yaml_load_typed(schema=Scenario, data=text, defaults=defaults)
    except Exception as error:  # Drake raises RuntimeError; yaml.YAMLError too.
        message = " ".join(str(error).split())
        raise ScenarioError(f"{where}: {message}") from None


def LoadScenario(
    *,
    filename: str | Path | None = None,
    data: str | None = None,
    scenario_name: str | None = None,
    defaults: Scenario | None = None,
) -> Scenario:
    """Loads and validates a scenario, in layers (as manipulation's station.py).

    Each given source is read on top of the previous one, in this order:
    ``defaults`` (the paper's values when None), the shipped scenario
    ``scenario_name``, the YAML file ``filename``, the YAML text ``data``.  A
    key a layer leaves out keeps the value below it, so
    ``LoadScenario(scenario_name="paper", data="duration_s: 3")`` is the paper
    run cut to 3 s.  Unlike manipulation's, ``scenario_name`` names a shipped
    scenario (``shipped_scenario_names()``), not a key inside a file.

    Returns:
        The validated Scenario (a new object; ``defaults`` is not modified).

    Raises:
        ScenarioError: a file is missing or malformed, has an unknown key, or
            holds a value that fails validate_scenario; the message names the
            source and the field.
    """
    if defaults is not None:
        validate_scenario(defaults, where="defaults")
    scenario = copy.deepcopy(defaults) if defaults is not None else Scenario()
    layers = [("defaults" if defaults is not None else "scenario", scenario)]
    if scenario_name is not None:
        path = shipped_scenario_path(scenario_name)
        layers.append((str(path), _load_layer(_read_text(path), str(path), layers[-1][1])))
    if filename is not None:
        if not isinstance(filename, (str, Path)):
            raise ScenarioError(f"filename must be a path, got {type(filename).__name__}")
        path = Path(filename)
        layers.append((str(path), _load_layer(_read_text(path), str(path), layers[-1][1])))
    if data is not None:
        if not isinstance(data, str):
            raise ScenarioError(f"data must be YAML text (a str), got {type(data).__name__}")
        layers.append(("scenario data", _load_layer(data, "scenario data", layers[-1][1])))
    where, scenario = layers[-1]
    try:
        validate_scenario(scenario, where=where)
    except ScenarioError as error:
        # Name the first layer that brought the bad value, not the last one read.
        message = str(error).removeprefix(f"{where}: ")
        for source, partial in layers:
            try:
                validate_scenario(partial, where=source)
            except ScenarioError as earlier:
                if str(earlier).removeprefix(f"{source}: ") == message:
                    raise earlier from None
        raise
    return scenario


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
        if isinstance(left, (Transform, SimulatorConfig)) or dataclasses.is_dataclass(left):
            left, right = yaml_dump_typed(left), yaml_dump_typed(right)
        if left != right:
            differences.append(entry.name)
    return differences


def scenario_from_argument(source: str) -> Scenario:
    """A command line's ``--scenario``: a shipped name (``paper``) or a YAML path."""
    if source in shipped_scenario_names():
        return LoadScenario(scenario_name=source)
    path = Path(source)
    if not source or not (path.exists() or path.suffix):
        raise ScenarioError(
            f"--scenario {source!r} is neither a shipped scenario "
            f"({', '.join(shipped_scenario_names())}) nor a scenario file"
        )
    return LoadScenario(filename=path)


class _TagTolerantLoader(yaml.SafeLoader):
    """Reads Drake's tagged values (``!Rpy {...}``) as plain YAML nodes."""


def _construct_tagged(loader, tag_suffix, node):
    if isinstance(node, yaml.MappingNode):
        return loader.construct_mapping(node, deep=True)
    if isinstance(node, yaml.SequenceNode):
        return loader.construct_sequence(node, deep=True)
    return loader.construct_scalar(node)


_TagTolerantLoader.add_multi_constructor("!", _construct_tagged)


def _is_number(value) -> bool:
    """A YAML number as Drake reads it.

    PyYAML follows YAML 1.1, where ``1e-5`` and ``1.0e300`` (no dot, or no
    exponent sign) are strings; Drake's loader reads them as numbers, so a
    string that parses as a float counts as one.
    """
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            return False
        return True
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_python_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.floating, np.integer))


def _check_node(value, schema, dotted: str, where: str, *, from_yaml: bool = True) -> None:
    """Checks one value against a field type, naming the field on error.

    ``from_yaml``: the value is a parsed YAML node (dataclasses are mappings,
    numbers may be YAML 1.2 strings); else a value set in Python.
    """
    origin = typing.get_origin(schema)
    if schema is float:
        if not (_is_number(value) if from_yaml else _is_python_number(value)):
            raise ScenarioError(f"{where}: {dotted} must be a number, got {value!r}")
    elif schema is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: {dotted} must be a string, got {value!r}")
    elif origin is list:
        (item_type,) = typing.get_args(schema)
        if not isinstance(value, list if from_yaml else (list, tuple, np.ndarray)):
            raise ScenarioError(f"{where}: {dotted} must be a list, got {value!r}")
        for i, item in enumerate(value):
            _check_node(item, item_type, f"{dotted}[{i}]", where, from_yaml=from_yaml)
    elif dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        if from_yaml:
            if not isinstance(value, dict):
                raise ScenarioError(f"{where}: {dotted} must be a mapping of keys, got {value!r}")
            items = [(key, item) for key, item in value.items() if key in hints]
        else:
            if not isinstance(value, schema):
                raise ScenarioError(
                    f"{where}: {dotted} must be of type {schema.__name__}, "
                    f"got {type(value).__name__}"
                )
            items = [(key, getattr(value, key)) for key in hints]
        for key, item in items:
            _check_node(item, hints[key], f"{dotted}.{key}", where, from_yaml=from_yaml)
    elif from_yaml and not isinstance(value, dict):  # Drake's structs: Transform, SimulatorConfig.
        raise ScenarioError(f"{where}: {dotted} must be a mapping of keys, got {value!r}")
    elif not from_yaml and isinstance(schema, type) and not isinstance(value, schema):
        raise ScenarioError(f"{where}: {dotted} must be a {schema.__name__}, got {value!r}")


def _check_yaml_types(text: str, where: str) -> None:
    """Names the field of a wrongly typed value before Drake's loader sees it.

    Drake's yaml_load_typed rejects such a file too, but its message does not
    always say which key; unknown keys and malformed YAML are left to it.
    """
    try:
        document = yaml.load(text, Loader=_TagTolerantLoader)
    except yaml.YAMLError:
        return  # malformed: Drake's loader reports it with its position.
    if document is None:
        raise ScenarioError(f"{where}: the scenario file is empty")
    if not isinstance(document, dict):
        raise ScenarioError(f"{where}: a scenario must be a mapping of keys, got {document!r}")
    hints = typing.get_type_hints(Scenario)
    for key, value in document.items():
        if not isinstance(key, str):
            raise ScenarioError(f"{where}: keys must be field names, got {key!r}")
        if key in hints:
            _check_node(value, hints[key], str(key), where)


def _get(scenario: Scenario, dotted: str):
    value = scenario
    for name in dotted.split("."):
        value = getattr(value, name)
    return value


# The numeric fields of Drake's SimulatorConfig (the rest are bools and a string).
_SIMULATOR_CONFIG_NUMBERS = ("max_step_size", "accuracy", "start_time", "target_realtime_rate")


# Drake's schemes that do not apply to this diagram: "cenic" needs a discrete
# MultibodyPlant named "plant" with contact.
_INAPPLICABLE_SCHEMES = ("cenic",)


def accepted_integration_schemes() -> tuple:
    """The SimulatorConfig.integration_scheme values a scenario accepts."""
    return tuple(s for s in GetIntegrationSchemes() if s not in _INAPPLICABLE_SCHEMES)


def _all_numbers(value, prefix: str):
    """Yields (dotted name, number) for every number inside a dataclass.

    Lists, tuples and numpy arrays are walked, numpy scalars count as numbers,
    and so do the numbers of SimulatorConfig and of arm_mount's translation.
    """
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            yield from _all_numbers(getattr(value, f.name), f"{prefix}{f.name}.")
    elif isinstance(value, SimulatorConfig):
        for name in _SIMULATOR_CONFIG_NUMBERS:
            yield from _all_numbers(getattr(value, name), f"{prefix}{name}.")
    elif isinstance(value, Transform):
        yield from _all_numbers(np.asarray(value.translation), f"{prefix}translation.")
    elif isinstance(value, (list, tuple, np.ndarray)):
        for i, item in enumerate(value):
            yield from _all_numbers(item, f"{prefix[:-1]}[{i}].")
    elif _is_python_number(value):
        yield prefix[:-1], float(value)


def validate_scenario(scenario: Scenario, where: str = "scenario") -> None:
    """Checks that a scenario is physically meaningful.

    Raises:
        ScenarioError: naming ``where`` and the offending field.
    """
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"{where}: expected a Scenario, got {type(scenario).__name__}")
    for name, hint in typing.get_type_hints(Scenario).items():
        _check_node(getattr(scenario, name), hint, name, where, from_yaml=False)
    for name, number in _all_numbers(scenario, ""):
        if not math.isfinite(number):
            raise ScenarioError(f"{where}: {name} must be a finite number, got {number}")
        if abs(number) > MAX_MAGNITUDE:
            raise ScenarioError(
                f"{where}: {name} = {number!r} is beyond the +-{MAX_MAGNITUDE:g} this model "
                "is meant for"
            )
    if not scenario.arm_mount.IsDeterministic():
        raise ScenarioError(f"{where}: arm_mount must be a fixed pose, not a random one")
    try:
        X_NA = scenario.arm_mount.GetDeterministicValue()
    except RuntimeError:  # Drake refuses a NaN angle or axis.
        raise ScenarioError(f"{where}: arm_mount must hold finite numbers") from None
    if not np.all(np.isfinite(X_NA.GetAsMatrix4())):
        raise ScenarioError(f"{where}: arm_mount must hold finite numbers")
    R_NA = X_NA.rotation().matrix()
    if not np.allclose(R_NA.T @ R_NA, np.eye(3), atol=1e-9) or np.linalg.det(R_NA) < 0:
        raise ScenarioError(
            f"{where}: arm_mount.rotation is not a rotation (an AngleAxis needs a non-zero axis)"
        )
    config = scenario.simulator_config
    if config.start_time != 0.0:
        raise ScenarioError(
            f"{where}: simulator_config.start_time must be 0 (a run starts at t = 0), "
            f"got {config.start_time:g}"
        )
    rate = config.target_realtime_rate
    if rate < 0 or 0 < rate < MIN_POSITIVE:
        raise ScenarioError(
            f"{where}: simulator_config.target_realtime_rate must be 0 (as fast as possible) "
            f"or at least {MIN_POSITIVE:g}, got {rate:g}"
        )
    for name in _VECTOR3_FIELDS:
        if len(_get(scenario, name)) != 3:
            raise ScenarioError(f"{where}: {name} must have 3 numbers")
    for name in _VECTOR2_FIELDS:
        if len(_get(scenario, name)) != 2:
            raise ScenarioError(f"{where}: {name} must have 2 numbers [P, D]")
    for name in _POSITIVE_FIELDS:
        value = _get(scenario, name)
        if not value > 0:
            raise ScenarioError(f"{where}: {name} must be positive, got {value}")
        if value < MIN_POSITIVE:
            raise ScenarioError(
                f"{where}: {name} = {value:g} is below the {MIN_POSITIVE:g} this model is meant for"
            )
    for name in _NON_NEGATIVE_GAINS:
        if min(_get(scenario, name)) < 0:
            raise ScenarioError(
                f"{where}: {name} must be non-negative (a negative gain is positive "
                f"feedback), got {list(_get(scenario, name))}"
            )
    scheme = scenario.simulator_config.integration_scheme
    if scheme not in accepted_integration_schemes():
        raise ScenarioError(
            f"{where}: simulator_config.integration_scheme must be one of "
            f"{list(accepted_integration_schemes())}, got {scheme!r}"
        )
    if scenario.quadrotor.Jr_kg_m2 < 0:
        raise ScenarioError(f"{where}: quadrotor.Jr_kg_m2 must be non-negative")
    if not 0 < scenario.cascade_gains.min_cos_tilt < 1:
        raise ScenarioError(f"{where}: cascade_gains.min_cos_tilt must be in (0, 1)")
    for name, choices in _CHOICES.items():
        value = getattr(scenario, name)
        if value not in choices:
            raise ScenarioError(f"{where}: {name} must be one of {list(choices)}, got {value!r}")
    if scenario.log_period_s > scenario.duration_s:
        raise ScenarioError(f"{where}: log_period_s must not exceed duration_s")
    kinematics = ArmKinematics()
    distance = kinematics.distance_from_shoulder(X_NA, scenario.rally_point_m)
    if distance > kinematics.reach:
        raise ScenarioError(
            f"{where}: rally_point_m {list(scenario.rally_point_m)} is out of the arm's "
            f"reach: {distance:.3f} m from the shoulder, reach {kinematics.reach:.3f} m"
        )
