"""Checks that a scenario is well typed and physically meaningful.

Two checks, each naming the source and the field in one ScenarioError line:
the types of a YAML document before Drake's loader reads it (its own messages do
not always say which key), and ``validate_scenario`` on a Scenario object, for
values from YAML and from Python alike (numbers finite and within plausibility
bounds, lengths, signs, choices, the mount a rotation, the rally point in reach).
"""

import dataclasses
import difflib
import math
import os
import re
import typing

import numpy as np
import yaml
from pydrake.common.schema import Transform
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from recovery_drake.model.aerodynamics import gust_build_up_s
from recovery_drake.model.arm_kinematics import (
    ARM_LINK_LENGTHS_M,
    ELBOW_SIGN,
    JOINT_VELOCITY_REFERENCES,
    ArmKinematics,
)
from recovery_drake.model.carrier import carrier_acceleration
from recovery_drake.model.frames import GRAVITY_M_PER_S2
from recovery_drake.model.quadrotor_dynamics import HORIZONTAL_SIGN
from recovery_drake.model.turbulence import FOOT_M, LOW_ALTITUDE_RANGE_FT, low_altitude_parameters
from recovery_drake.scenario.schema import (
    ARM_MOTOR_MODELS,
    ARM_PLANNERS,
    GRASP_MODELS,
    QUADROTOR_CONTROLLERS,
    ROTOR_MODELS,
    SATELLITE_GRADES,
    SENSING_MODELS,
    SYSTEMS_BACKENDS,
    TURBULENCE_INTENSITIES,
    RotorParameters,
    Scenario,
    ScenarioError,
)

# Plausibility bounds (SI units) on every number, and on every positive one:
# far beyond the paper's scales, they keep float arithmetic meaningful.
MAX_MAGNITUDE = 1e6
MIN_POSITIVE = 1e-9
# Positive fields whose floor is not MIN_POSITIVE: a tight reference run
# (benchmarks/accuracy.py) asks runge_kutta5 for 1e-10.
_POSITIVE_FLOORS = {"simulator_config.accuracy": 1e-12}
# A log period below this would take hours for a paper run (s).
MIN_STEP_S = 1e-6
# The shortest max_step_size (s): a 15 s run at 1e-6 s is 15 million steps,
# about 2 h here; 1e-4 s is 150,000, a minute or two.
MIN_MAX_STEP_S = 1e-4
# The shortest turbulence noise period (s): a noise sample a period; at 1e-6 s
# a 15 s run draws 15 million, about 3 h.
MIN_NOISE_PERIOD_S = 1e-3
# The longest a paced run (target_realtime_rate) may take in wall time (s).
MAX_PACED_RUN_S = 3600.0
# The logged samples one run keeps in memory (25 doubles each: 200 MB at 1e6).
MAX_LOG_SAMPLES = 1e6
# Above this a rotor drag coefficient (1/s) would make the velocity stiffer
# than the attitude loop's fast poles (-101.7 and -160.7 /s) and the run crawl.
MAX_ROTOR_DRAG_PER_S = 100.0
# Sensor and estimator rates (Hz): below 0.1 Hz a run sees a handful of
# samples; above 1 kHz the discrete events cost minutes a run (10 kHz: 10 min).
MIN_SENSOR_RATE_HZ = 0.1
MAX_SENSOR_RATE_HZ = 1000.0
# A sensor's latency (s): more than a second is no recovery's sensing, and
# the filter re-runs its history over it.
MAX_SENSOR_LATENCY_S = 1.0
# The held quadrotor's natural frequency on the gripper's spring (rad/s).
MAX_GRASP_FREQUENCY_RAD_PER_S = 200.0
# The shortest thrust ramp and stow the gripper takes (s): a blend over less is
# a step, which the integrator cannot take through (0 divides by zero).
MIN_GRASP_BLEND_S = 0.01
# The arm's joint position limits (rad), as in models/recovery_arm.urdf.
ARM_JOINT_LIMIT_RAD = math.pi
# At idle thrust the spring carries the rest of the weight; a gripper that sags
# more than this many capture radii under it does not hold the quadrotor in its
# jaws (a 1e-6 N/m spring was "held" 1.1 m from the tip).
MAX_GRASP_SAG_CAPTURE_RADII = 2.0
# A rotor's yaw reaction torque per newton of thrust (m): propellers have
# c_Q / c_T of 0.01 to 0.03 m; ten times the largest is no propeller.
MAX_YAW_TORQUE_PER_THRUST_M = 0.3
# A rotor's thrust lag (s): below 1 ms the lag is stiffer than any step the
# integrator takes at the paper's accuracy; above 1 s no quadrotor flies.
MIN_MOTOR_TIME_CONSTANT_S = 1e-3
MAX_MOTOR_TIME_CONSTANT_S = 1.0
# A carrier manoeuvre's bounds: at most 2 g, and no shorter than 0.1 s (a
# shorter bump is a shock, beyond the rigid carrier this models).
MAX_CARRIER_ACCELERATION_M_PER_S2 = 2 * GRAVITY_M_PER_S2
MIN_MANOEUVRE_S = 0.1
# The largest seed (and count) a scenario takes: Drake's YAML integers are int64.
MAX_SEED = 2**63 - 1
# Below this horizontal airspeed (m/s) Taylor's frozen field, behind the
# Dryden model, means nothing (the carrier does not fly through the turbulence).
MIN_TURBULENCE_AIRSPEED_M_PER_S = 1.0
# Winds and carrier speeds beyond this (m/s) are no multicopter recovery: a
# linear rotor drag model and the paper's controller mean nothing there.
MAX_AIR_SPEED_M_PER_S = 100.0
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
    "air.mean_wind_m_per_s",
    "air.carrier_velocity_m_per_s",
    "air.rotor_drag_per_s",
    "grasp.stow_positions_rad",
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
    "rotors.max_thrust_per_rotor_N",
    "rotors.yaw_torque_per_thrust_m",
    "rotors.motor_time_constant_s",
    "integral_controller.anti_windup_band_m",
    "integral_controller.anti_windup_speed_m_per_s",
    "integral_controller.approach_limit_m",
    "predictive_planner.planning_period_s",
    "predictive_planner.reference_period_s",
    "predictive_planner.horizon_s",
    "predictive_planner.converge_s",
    "predictive_planner.speed_limit_fraction",
    "predictive_planner.torque_limit_fraction",
)
_NON_NEGATIVE_GAINS = _VECTOR2_FIELDS + ("arm_gains.kp", "arm_gains.kd")
_CHOICES = {
    "horizontal_model": tuple(HORIZONTAL_SIGN),
    "elbow_branch": tuple(ELBOW_SIGN),
    "joint_velocity_reference": JOINT_VELOCITY_REFERENCES,
    "systems": SYSTEMS_BACKENDS,
    "arm_motor_model": ARM_MOTOR_MODELS,
    "air.turbulence.intensity": TURBULENCE_INTENSITIES,
    "rotors.model": ROTOR_MODELS,
    "grasp.model": GRASP_MODELS,
    "sensing.model": SENSING_MODELS,
    "sensing.satellite.grade": tuple(SATELLITE_GRADES),
}


class _TagTolerantLoader(yaml.SafeLoader):
    """Reads Drake's tagged values (``!Rpy {...}``) as plain YAML nodes.

    Stricter than YAML's defaults where they would hide a mistake: a key given
    twice in one mapping is an error (YAML keeps the last silently), and
    numbers are resolved as YAML 1.2 does (``1e-5`` is a number, not a string),
    so a quoted ``"2"`` stays a string and is refused where a number belongs.
    """

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if not isinstance(key, (str, int, float, bool, type(None))):
                raise ScenarioError(
                    f"keys must be field names, got {_excerpt(key)} "
                    f"(line {key_node.start_mark.line + 1})"
                )
            if key in seen:
                raise ScenarioError(
                    f"{_excerpt(key)} is given twice in one mapping "
                    f"(line {key_node.start_mark.line + 1})"
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


# YAML 1.2's floats without a dot (1e-5, 1E+3), which YAML 1.1 reads as strings.
_TagTolerantLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?([0-9]+(\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+.0123456789"),
)


# Plain numbers that YAML 1.1 (Drake's Python loader) and YAML 1.2 read
# differently or that look like a typo: sexagesimal ``1:30`` (90), a leading
# zero ``017`` (octal 15), binary ``0b11``, digit separators ``1_000``.  They
# resolve, ahead of YAML's own number resolvers, to a marker that
# check_yaml_types refuses with the field's name.
_YAML11_NUMBER_TAG = "tag:recovery-drake,2026:yaml-1.1-number"
_YAML11_NUMBER = re.compile(
    r"""^(?:
        [-+]?[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?   # sexagesimal
      | [-+]?0[0-9_]+                                   # leading zero (1.1 octal)
      | [-+]?0b[01_]+                                   # binary
      | [-+]?0x[0-9a-fA-F_]*_[0-9a-fA-F_]*              # hexadecimal with separators
      | [-+]0x[0-9a-fA-F]+                              # signed hexadecimal
      | [-+]?(?=[0-9_.]*[0-9])[0-9_.]*_[0-9_.]*(?:[eE][-+]?[0-9]+)?  # digit separators
    )$""",
    re.X,
)


_UNREADABLE = object()


class _Yaml11Number(str):
    """A plain scalar of _YAML11_NUMBER; ``yaml11`` is what YAML 1.1 makes of it."""

    yaml11 = None


def _construct_yaml11_number(loader, node):
    value = _Yaml11Number(node.value)
    try:
        value.yaml11 = yaml.safe_load(node.value)
    except Exception:  # e.g. "0b_": int("", 2) fails inside PyYAML
        value.yaml11 = _UNREADABLE
    return value


# YAML 1.1's booleans that YAML 1.2 reads as strings.
_YAML11_BOOL = re.compile(r"^(?:yes|Yes|YES|no|No|NO|on|On|ON|off|Off|OFF)$")
_TagTolerantLoader.add_implicit_resolver(_YAML11_NUMBER_TAG, _YAML11_NUMBER, list("-+0123456789_."))
_TagTolerantLoader.add_implicit_resolver(_YAML11_NUMBER_TAG, _YAML11_BOOL, list("yYnNoO"))
for _first in "-+0123456789_.yYnNoO":  # ahead of YAML's own resolvers
    _resolvers = _TagTolerantLoader.yaml_implicit_resolvers[_first]
    _resolvers.insert(0, _resolvers.pop())
_TagTolerantLoader.add_constructor(_YAML11_NUMBER_TAG, _construct_yaml11_number)


def _refuse_yaml11_numbers(value, dotted: str, where: str) -> None:
    """Refuses every _Yaml11Number in a parsed document, naming its field."""
    if isinstance(value, _Yaml11Number):
        reading = value.yaml11
        if reading is _UNREADABLE:
            reading = "nothing (its parser fails)"
        else:
            reading = "a string" if isinstance(reading, str) else _excerpt(reading)
        raise ScenarioError(
            f"{where}: {dotted} = {_excerpt(str(value))} is a YAML 1.1 form (sexagesimal, "
            f"leading zero, binary, digit separators, yes/no/on/off) that Drake's loader "
            f"reads as {reading}: write plain decimal numbers, true or false"
        )
    if isinstance(value, dict):
        for key, item in value.items():
            _refuse_yaml11_numbers(item, f"{dotted}.{key}" if dotted else str(key), where)
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _refuse_yaml11_numbers(item, f"{dotted}[{i}]", where)


class _TaggedMapping(dict):
    """A mapping read with a tag (``!Rpy {...}``); ``tag`` is the tag without "!"."""

    tag = None


def _construct_tagged(loader, tag_suffix, node):
    if isinstance(node, yaml.MappingNode):
        mapping = _TaggedMapping(loader.construct_mapping(node, deep=True))
        mapping.tag = tag_suffix
        return mapping
    if isinstance(node, yaml.SequenceNode):
        return loader.construct_sequence(node, deep=True)
    scalar = _TaggedScalar(loader.construct_scalar(node))
    scalar.tag = tag_suffix
    return scalar


class _TaggedScalar(str):
    """A scalar read with a tag (``!Foo 0.5``): no scenario field takes one."""

    tag = None


# The rotations a scenario's mount may use, by tag, with their fields' types
# (Drake's schema.Rotation; !Uniform is random, and refused by validate_scenario).
_ROTATION_FIELDS = {
    "Identity": {},
    "Rpy": {"deg": "vector3"},
    "AngleAxis": {"angle_deg": "number", "axis": "vector3"},
    "Uniform": {},
}
_ROTATION_FORMS = "!Rpy { deg: [roll, pitch, yaw] } or !AngleAxis { angle_deg: a, axis: [x, y, z] }"


def _check_rotation(value, dotted: str, where: str) -> None:
    if not isinstance(value, _TaggedMapping) or value.tag not in _ROTATION_FIELDS:
        got = f"!{value.tag}" if isinstance(value, _TaggedMapping) else _excerpt(value)
        raise ScenarioError(f"{where}: {dotted} must be {_ROTATION_FORMS}, got {got}")
    fields = _ROTATION_FIELDS[value.tag]
    for key, item in value.items():
        name = f"{dotted}.{key}"
        if key not in fields:
            raise ScenarioError(
                f"{where}: {dotted} (!{value.tag}) has no field {_excerpt(key)}; "
                f"it takes {', '.join(fields) or 'none'}"
            )
        if fields[key] == "number":
            _check_node(item, float, name, where)
            numbers = [item]
        else:
            if not (isinstance(item, list) and len(item) == 3):
                raise ScenarioError(f"{where}: {name} must be 3 numbers, got {_excerpt(item)}")
            _check_node(item, list[float], name, where)
            numbers = item
        if not all(math.isfinite(number) for number in numbers):
            raise ScenarioError(f"{where}: {name} must hold finite numbers, got {_excerpt(item)}")


_TagTolerantLoader.add_multi_constructor("!", _construct_tagged)


def _is_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.floating, np.integer))


def _check_node(value, schema, dotted: str, where: str, *, from_yaml: bool = True) -> None:
    """Checks one value against a field type, naming the field on error.

    ``from_yaml``: the value is a parsed YAML node (dataclasses are mappings,
    numbers may be YAML 1.2 strings); else a value set in Python.
    """
    origin = typing.get_origin(schema)
    if isinstance(value, _TaggedScalar):
        raise ScenarioError(f"{where}: {dotted} takes no tag, got !{_cut(value.tag)}")
    if schema is float:
        # The loader resolves YAML 1.2's ``1e-5`` as a number; a quoted one is a string.
        if not _is_number(value):
            raise ScenarioError(f"{where}: {dotted} must be a number, got {_excerpt(value)}")
        if isinstance(value, int) and abs(value) > MAX_MAGNITUDE:  # before float() overflows
            raise ScenarioError(
                f"{where}: {dotted} = {_excerpt(value)} is beyond the +-{MAX_MAGNITUDE:g} "
                "this model is meant for"
            )
    elif schema is int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ScenarioError(f"{where}: {dotted} must be a whole number, got {_excerpt(value)}")
        if not 0 <= value <= MAX_SEED:
            raise ScenarioError(
                f"{where}: {dotted} must be in [0, {MAX_SEED}], got {_excerpt(int(value))}"
            )
    elif schema is str:
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: {dotted} must be a string, got {_excerpt(value)}")
    elif schema is bool:
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: {dotted} must be true or false, got {_excerpt(value)}")
    elif origin is list:
        (item_type,) = typing.get_args(schema)
        if not isinstance(value, list if from_yaml else (list, tuple, np.ndarray)):
            raise ScenarioError(f"{where}: {dotted} must be a list, got {_excerpt(value)}")
        for i, item in enumerate(value):
            _check_node(item, item_type, f"{dotted}[{i}]", where, from_yaml=from_yaml)
    elif dataclasses.is_dataclass(schema):
        hints = typing.get_type_hints(schema)
        if from_yaml:
            if not isinstance(value, dict):
                raise ScenarioError(
                    f"{where}: {dotted} must be a mapping of keys, got {_excerpt(value)}"
                )
            _refuse_tag_and_unknown_keys(value, hints, dotted, where)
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
        raise ScenarioError(f"{where}: {dotted} must be a mapping of keys, got {_excerpt(value)}")
    elif from_yaml:
        _check_drake_struct(value, schema, dotted, where)
    elif not from_yaml and isinstance(schema, type) and not isinstance(value, schema):
        raise ScenarioError(f"{where}: {dotted} must be a {schema.__name__}, got {_excerpt(value)}")


def _refuse_tag_and_unknown_keys(value: dict, fields, dotted: str, where: str) -> None:
    """A mapping read for a dataclass or a Drake struct takes no tag and no key
    that is not one of its fields (Drake's message names neither the mapping
    nor, in full, the field)."""
    if isinstance(value, _TaggedMapping):
        raise ScenarioError(f"{where}: {dotted} takes no tag, got !{_cut(value.tag)}")
    unknown = [key for key in value if key not in fields]
    if unknown:
        raise ScenarioError(
            f"{where}: {dotted}.{_cut(unknown[0])} is not a field of {dotted}; "
            f"its fields are {', '.join(fields)}"
        )


def _check_drake_struct(value: dict, schema, dotted: str, where: str) -> None:
    """Checks the fields of a Drake struct read from YAML (SimulatorConfig,
    Transform), whose loader's messages do not name the field, or, for a
    translation given as one number, silently read it as zero."""
    _refuse_tag_and_unknown_keys(
        value, [spec.name for spec in getattr(schema, "__fields__", ())], dotted, where
    )
    for spec in getattr(schema, "__fields__", ()):
        if spec.name not in value:
            continue
        item, name = value[spec.name], f"{dotted}.{spec.name}"
        if spec.type is bool:
            if not isinstance(item, bool):
                raise ScenarioError(f"{where}: {name} must be true or false, got {_excerpt(item)}")
        elif spec.type in (float, str):
            _check_node(item, spec.type, name, where)
        elif schema is Transform and spec.name == "translation":
            if isinstance(item, _TaggedMapping):
                continue  # a distribution: validate_scenario refuses a random mount
            if not (isinstance(item, list) and len(item) == 3):
                raise ScenarioError(
                    f"{where}: {name} must be a list of 3 numbers, got {_excerpt(item)}"
                )
            _check_node(item, list[float], name, where)
        elif schema is Transform and spec.name == "rotation":
            _check_rotation(item, name, where)
        elif schema is Transform and spec.name == "base_frame":
            if item is not None and not isinstance(item, str):
                raise ScenarioError(f"{where}: {name} must be a string, got {_excerpt(item)}")


# Bounds on a scenario document, far beyond any real one: they keep a hostile
# file (a "billion laughs" of aliases, a list nested thousands deep, a number
# of thousands of digits) from costing memory, time or a traceback.
MAX_DOCUMENT_CHARACTERS = 1_000_000
MAX_NESTING_DEPTH = 32
MAX_SCALAR_CHARACTERS = 1_000
_EXCERPT_CHARACTERS = 60


def _excerpt(value) -> str:
    """A value (its repr; an exception's text) for a message, as _cut cuts it."""
    return _cut(repr(value) if not isinstance(value, BaseException) else str(value))


def _cut(text) -> str:
    """A name or text for a message, on one line, cut to a short excerpt."""
    text = " ".join(str(text).split())
    if len(text) <= _EXCERPT_CHARACTERS:
        return text
    return text[:_EXCERPT_CHARACTERS] + f"... ({len(text)} characters)"


def _check_yaml_shape(text: str, where: str) -> None:
    """Refuses aliases, deep nesting, long scalars and huge documents, streaming.

    A scenario needs no YAML anchors or aliases; refusing them is what keeps
    Drake's loader from expanding an alias bomb.
    """
    if len(text) > MAX_DOCUMENT_CHARACTERS:
        raise ScenarioError(
            f"{where}: the scenario is {len(text)} characters, more than the "
            f"{MAX_DOCUMENT_CHARACTERS} a scenario needs"
        )
    depth = 0
    try:
        for event in yaml.parse(text, Loader=_TagTolerantLoader):
            line = event.start_mark.line + 1
            if (getattr(event, "tag", None) or "").startswith("tag:yaml.org,2002:"):
                # !!int 017 is 15 to Drake's loader; !!python/... is no scenario.
                raise ScenarioError(
                    f"{where}: line {line}: explicit YAML type tags (!!int, !!float, ...) "
                    "are not allowed in a scenario"
                )
            if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
                raise ScenarioError(
                    f"{where}: line {line}: YAML anchors and aliases are not allowed in a scenario"
                )
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_NESTING_DEPTH:
                    raise ScenarioError(
                        f"{where}: line {line}: nested more than {MAX_NESTING_DEPTH} levels deep"
                    )
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
            elif isinstance(event, yaml.ScalarEvent) and len(event.value) > MAX_SCALAR_CHARACTERS:
                raise ScenarioError(
                    f"{where}: line {line}: a value of {len(event.value)} characters, more than "
                    f"{MAX_SCALAR_CHARACTERS}"
                )
    except yaml.YAMLError:
        return  # malformed: Drake's loader reports it with its position.


def read_yaml_document(text: str):
    """The YAML document as plain Python values, read as check_yaml_types reads
    it (numbers as YAML 1.2 has them, tags kept as plain nodes).

    Raises:
        yaml.YAMLError: malformed YAML; ScenarioError: a key given twice.
    """
    return yaml.load(text, Loader=_TagTolerantLoader)


def check_yaml_types(text: str, where: str, schema=None, noun: str = "scenario") -> None:
    """Names the field of a wrongly typed value before Drake's loader sees it.

    Drake's yaml_load_typed rejects such a file too, but its message does not
    always say which key; unknown keys and malformed YAML are left to it.

    Args:
        schema: the dataclass the document holds (default Scenario).
        noun: what the document is called in messages ("scenario", "sweep spec").
    """
    schema = Scenario if schema is None else schema
    _check_yaml_shape(text, where)
    try:
        document = yaml.load(text, Loader=_TagTolerantLoader)
    except yaml.YAMLError:
        return  # malformed: Drake's loader reports it with its position.
    except ScenarioError as error:  # a key given twice
        raise ScenarioError(f"{where}: {error}") from None
    except ValueError as error:  # e.g. an integer past Python's digit limit
        raise ScenarioError(f"{where}: a value cannot be read: {_excerpt(error)}") from None
    if document is None:
        raise ScenarioError(f"{where}: the {noun} file is empty")
    if not isinstance(document, dict):
        raise ScenarioError(
            f"{where}: a {noun} must be a mapping of keys, got {_excerpt(document)}"
        )
    if isinstance(document, _TaggedMapping):
        raise ScenarioError(f"{where}: a {noun} takes no tag, got !{_cut(document.tag)}")
    hints = typing.get_type_hints(schema)
    for key, value in document.items():
        if not isinstance(key, str):
            raise ScenarioError(f"{where}: keys must be field names, got {_excerpt(key)}")
        _refuse_yaml11_numbers(value, key, where)
        if key not in hints:
            close = difflib.get_close_matches(key, list(hints), n=1)
            listed = ", ".join(hints)
            if close:
                hint = f"did you mean {close[0]}?"
            elif len(listed) <= _MAX_LISTED_FIELDS:
                hint = f"the fields are {listed}"
            else:  # the Scenario's 34: its shipped paper.yaml sets every one
                hint = f"the {len(hints)} fields are all set in the shipped paper.yaml"
            raise ScenarioError(f"{where}: {_cut(key)} is not a {noun} field; {hint}")
        if key in hints:
            _check_node(value, hints[key], str(key), where)


# A field list longer than this (characters) is not written into an error line.
_MAX_LISTED_FIELDS = 300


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


# Drake's schemes without an error estimate: ApplySimulatorConfig puts them in
# fixed-step mode whatever use_error_control says, so they step at
# max_step_size and accuracy does not govern them (tests/test_integrators.py
# holds the list to Drake's integrators).
FIXED_STEP_SCHEMES = ("explicit_euler", "semi_explicit_euler", "runge_kutta2")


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
            if f.type is int:  # a seed or a count: checked on its own
                continue
            yield from _all_numbers(getattr(value, f.name), f"{prefix}{f.name}.")
    elif isinstance(value, SimulatorConfig):
        for name in _SIMULATOR_CONFIG_NUMBERS:
            yield from _all_numbers(getattr(value, name), f"{prefix}{name}.")
    elif isinstance(value, Transform):
        if value.IsDeterministic():  # a random one is refused by validate_scenario
            yield from _all_numbers(np.asarray(value.translation), f"{prefix}translation.")
            rotation = value.rotation.value
            for name in ("deg", "angle_deg", "axis"):
                if hasattr(rotation, name):
                    numbers = np.asarray(getattr(rotation, name), float)
                    yield from _all_numbers(
                        numbers if numbers.ndim else float(numbers), f"{prefix}rotation.{name}."
                    )
    elif isinstance(value, (list, tuple, np.ndarray)):
        for i, item in enumerate(value):
            yield from _all_numbers(item, f"{prefix[:-1]}[{i}].")
    elif _is_number(value):
        try:
            yield prefix[:-1], float(value)
        except OverflowError:  # an int of hundreds of digits
            yield prefix[:-1], math.copysign(math.inf, value)


def _check_manoeuvres(scenario, where: str, duration_s: float = None) -> None:
    """Each carrier manoeuvre: within the run, a duration, a plausible acceleration,
    and all of them together at most 2 g."""
    run = scenario.duration_s if duration_s is None else duration_s
    for i, manoeuvre in enumerate(scenario.carrier_manoeuvres):
        name = f"carrier_manoeuvres[{i}]"
        peak = manoeuvre.peak_acceleration_m_per_s2
        if len(peak) != 3:
            raise ScenarioError(f"{where}: {name}.peak_acceleration_m_per_s2 must have 3 numbers")
        if not MIN_MANOEUVRE_S <= manoeuvre.duration_s:
            raise ScenarioError(
                f"{where}: {name}.duration_s must be at least {MIN_MANOEUVRE_S:g} s, "
                f"got {manoeuvre.duration_s:g}"
            )
        if not (0 <= manoeuvre.start_s and manoeuvre.start_s + manoeuvre.duration_s <= run):
            raise ScenarioError(
                f"{where}: {name} runs from {manoeuvre.start_s:g} s to "
                f"{manoeuvre.start_s + manoeuvre.duration_s:g} s: it must lie within the run, "
                f"[0, {run:g}] s"
            )
        magnitude = float(np.linalg.norm(peak))
        if not 0 < magnitude <= MAX_CARRIER_ACCELERATION_M_PER_S2:
            raise ScenarioError(
                f"{where}: {name}.peak_acceleration_m_per_s2 must be non-zero and at most "
                f"{MAX_CARRIER_ACCELERATION_M_PER_S2:g} m/s^2 (2 g), got {list(peak)}"
            )
    if len(scenario.carrier_manoeuvres) > 1:
        # Overlapping bumps add: the sum's peak, sampled finely and at every
        # bump's middle (where each peaks), must stay within the bound too.
        table = [
            [m.start_s, m.duration_s, *m.peak_acceleration_m_per_s2]
            for m in scenario.carrier_manoeuvres
        ]
        # The sum is smooth and zero outside the bumps: 401 samples over each
        # bump find its largest value to within 1e-5 of the peak.  A bump that
        # overlaps no other is within the bound on its own (checked above),
        # and over one that does only the bumps it overlaps add: so the cost
        # grows with the overlaps, not with the square of the count.
        peak = 0.0
        for row in table:
            start, end = row[0], row[0] + row[1]
            group = [other for other in table if other[0] < end and other[0] + other[1] > start]
            if len(group) < 2:
                continue
            times = np.linspace(start, end, 401)
            peak = max(
                peak, max(float(np.linalg.norm(carrier_acceleration(t, group))) for t in times)
            )
        if peak > MAX_CARRIER_ACCELERATION_M_PER_S2 * (1 + 1e-9):
            raise ScenarioError(
                f"{where}: carrier_manoeuvres overlap to {peak:.4g} m/s^2, more than the "
                f"{MAX_CARRIER_ACCELERATION_M_PER_S2:g} m/s^2 (2 g) a carrier is modelled for"
            )


def check_timed_inputs(scenario: Scenario, duration_s: float) -> None:
    """The gusts and manoeuvres against a run of ``duration_s`` (a --duration or
    run_scenario's), as validate_scenario checks them against duration_s.

    Raises:
        ScenarioError: naming the run's duration and the field.
    """
    _check_gusts(scenario, f"for a run of {duration_s:g} s", duration_s)
    _check_manoeuvres(scenario, f"for a run of {duration_s:g} s", duration_s)


def _check_grasp(scenario, where: str) -> None:
    """scenario.grasp (its model a choice, checked first): a stiffness, a damping and a
    force limit."""
    grasp = scenario.grasp
    for name in ("stiffness_N_per_m", "max_force_N", "max_capture_speed_m_per_s"):
        if not getattr(grasp, name) > 0:
            raise ScenarioError(
                f"{where}: grasp.{name} must be positive, got {getattr(grasp, name):g}"
            )
    if grasp.damping_N_s_per_m < 0:
        raise ScenarioError(
            f"{where}: grasp.damping_N_s_per_m must be non-negative, got "
            f"{grasp.damping_N_s_per_m:g}"
        )
    closing = grasp.stiffness_N_per_m * scenario.capture_radius_m
    if grasp.is_on() and closing >= grasp.max_force_N:
        raise ScenarioError(
            f"{where}: grasp.max_force_N = {grasp.max_force_N:g} N is no more than the pull "
            f"of closing at the capture radius, stiffness_N_per_m x capture_radius_m = "
            f"{closing:g} N: the grasp would break as it closes"
        )
    if not (math.isfinite(grasp.confirmation_s) and grasp.confirmation_s >= 0):
        raise ScenarioError(
            f"{where}: grasp.confirmation_s must be a non-negative time, got "
            f"{grasp.confirmation_s:g}"
        )
    for name in ("thrust_ramp_s", "stow_s"):
        value = getattr(grasp, name)
        if not (math.isfinite(value) and value >= MIN_GRASP_BLEND_S):
            raise ScenarioError(
                f"{where}: grasp.{name} must be at least {MIN_GRASP_BLEND_S:g} s (a blend "
                f"over less is a step), got {value:g}"
            )
    if not 0.0 <= grasp.idle_thrust_fraction < 1.0:
        raise ScenarioError(
            f"{where}: grasp.idle_thrust_fraction must be in [0, 1) (of the hover thrust), "
            f"got {grasp.idle_thrust_fraction:g}"
        )
    for i, angle in enumerate(grasp.stow_positions_rad):
        if not abs(angle) <= ARM_JOINT_LIMIT_RAD:
            raise ScenarioError(
                f"{where}: grasp.stow_positions_rad[{i}] must be within the joint limits "
                f"[-pi, pi] rad (models/recovery_arm.urdf), got {angle:g}"
            )
    # The spring's sag under the weight the idle thrust leaves: m g (1 - f) / k.
    load = scenario.quadrotor.mass_kg * GRAVITY_M_PER_S2 * (1.0 - grasp.idle_thrust_fraction)
    sag = load / grasp.stiffness_N_per_m
    if grasp.is_on() and sag > MAX_GRASP_SAG_CAPTURE_RADII * scenario.capture_radius_m:
        raise ScenarioError(
            f"{where}: grasp.stiffness_N_per_m = {grasp.stiffness_N_per_m:g} N/m is too soft: "
            f"at idle thrust it would sag {sag:.3g} m under the {load:.3g} N it carries, more "
            f"than {MAX_GRASP_SAG_CAPTURE_RADII:g} x capture_radius_m"
        )
    # The grasp's natural frequency sqrt(k / m): past the attitude loops'
    # fastest pole it would make the run stiff (and no gripper is that stiff).
    omega = math.sqrt(grasp.stiffness_N_per_m / scenario.quadrotor.mass_kg)
    if omega > MAX_GRASP_FREQUENCY_RAD_PER_S:
        raise ScenarioError(
            f"{where}: grasp.stiffness_N_per_m = {grasp.stiffness_N_per_m:g} N/m gives the "
            f"held quadrotor a natural frequency of {omega:.4g} rad/s, above the "
            f"{MAX_GRASP_FREQUENCY_RAD_PER_S:g} rad/s this model resolves"
        )


def _check_sensing(scenario, where: str) -> None:
    """scenario.sensing (its model and grade choices, checked first): rates, latencies
    in whole samples."""
    sensing = scenario.sensing
    for name in ("satellite", "vision", "inertial", "estimator"):
        rate = getattr(sensing, name).rate_hz
        if not MIN_SENSOR_RATE_HZ <= rate <= MAX_SENSOR_RATE_HZ:
            raise ScenarioError(
                f"{where}: sensing.{name}.rate_hz must be in [{MIN_SENSOR_RATE_HZ:g}, "
                f"{MAX_SENSOR_RATE_HZ:g}] Hz, got {rate:g}"
            )
    for name in ("satellite", "vision", "inertial"):
        sensor = getattr(sensing, name)
        samples = sensor.latency_s * sensor.rate_hz
        if (
            not 0 <= sensor.latency_s <= MAX_SENSOR_LATENCY_S
            or abs(samples - round(samples)) > 1e-6
        ):
            raise ScenarioError(
                f"{where}: sensing.{name}.latency_s must be a whole number of its sample "
                f"periods (1 / rate_hz = {1 / sensor.rate_hz:.6g} s) from 0 to "
                f"{MAX_SENSOR_LATENCY_S:g} s, got {sensor.latency_s:g} s ({samples:.6g} periods)"
            )
    for name in ("satellite", "vision"):
        rate = getattr(sensing, name).rate_hz
        if rate > sensing.estimator.rate_hz:
            raise ScenarioError(
                f"{where}: sensing.{name}.rate_hz = {rate:g} Hz is faster than the "
                f"estimator's {sensing.estimator.rate_hz:g} Hz: the filter reads each sensor "
                "once a step and would drop samples"
            )
    if not sensing.estimator.acceleration_noise > 0:
        raise ScenarioError(
            f"{where}: sensing.estimator.acceleration_noise must be positive (with none the "
            "filter trusts its model exactly and stops listening), got "
            f"{sensing.estimator.acceleration_noise:g}"
        )
    for name, value in (
        ("vision.sigma_m", sensing.vision.sigma_m),
        ("vision.range_m", sensing.vision.range_m),
        ("inertial.sigma_attitude_rad", sensing.inertial.sigma_attitude_rad),
        ("inertial.sigma_rate_rad_per_s", sensing.inertial.sigma_rate_rad_per_s),
        ("estimator.acceleration_noise", sensing.estimator.acceleration_noise),
        ("estimator.bias_noise", sensing.estimator.bias_noise),
    ):
        if not value >= 0:
            raise ScenarioError(f"{where}: sensing.{name} must be non-negative, got {value:g}")
    if sensing.vision.sigma_m <= 0 or sensing.vision.range_m <= 0:
        raise ScenarioError(
            f"{where}: sensing.vision.sigma_m and range_m must be positive (an exact "
            f"camera makes the filter singular), got {sensing.vision.sigma_m:g} and "
            f"{sensing.vision.range_m:g}"
        )
    sigma = sensing.estimator.initial_sigma
    if len(sigma) != 3 or min(sigma) <= 0:
        raise ScenarioError(
            f"{where}: sensing.estimator.initial_sigma must be 3 positive numbers "
            f"[position m, velocity m/s, bias m/s^2], got {list(sigma)}"
        )


def _first_difference(value, default, path: str):
    """The dotted path of the first field where ``value`` differs from ``default``
    (dataclasses walked field by field), and the default there; None if equal."""
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            found = _first_difference(
                getattr(value, f.name), getattr(default, f.name), f"{path}.{f.name}"
            )
            if found is not None:
                return found
        return None
    return None if value == default else (path, default)


def _check_unused_settings(scenario, where: str) -> None:
    """Refuses a setting that the scenario's choice of model leaves unused, as
    rotors.* with rotors.model ideal is (_check_rotors): the same one line, so
    an accepted option is never a silently ignored one."""
    defaults = Scenario()
    turbulence = scenario.air.turbulence
    switches = [
        # (off, the section, its default, the fields to compare, the switch, the fix)
        (
            not scenario.grasp.is_on(),
            scenario.grasp,
            defaults.grasp,
            "grasp",
            ("model",),
            "grasp.model none",
            "grasp.model: spring_damper",
        ),
        (
            not scenario.sensing.is_estimated(),
            scenario.sensing,
            defaults.sensing,
            "sensing",
            ("model",),
            "sensing.model exact",
            "sensing.model: estimated",
        ),
        (
            scenario.quadrotor_controller == "cascade",
            scenario.integral_controller,
            defaults.integral_controller,
            "integral_controller",
            (),
            "quadrotor_controller cascade",
            "quadrotor_controller: integral",
        ),
        (
            scenario.arm_planner == "paper",
            scenario.predictive_planner,
            defaults.predictive_planner,
            "predictive_planner",
            (),
            "arm_planner paper",
            "arm_planner: predictive",
        ),
        (
            not turbulence.is_on(),
            turbulence,
            defaults.air.turbulence,
            "air.turbulence",
            ("intensity",),
            "air.turbulence.intensity none",
            "an intensity",
        ),
    ]
    for off, section, default, name, switch_fields, switch, fix in switches:
        if not off:
            continue
        for f in dataclasses.fields(section):
            if f.name in switch_fields:
                continue
            found = _first_difference(
                getattr(section, f.name), getattr(default, f.name), f"{name}.{f.name}"
            )
            if found is not None:
                path, value = found
                raise ScenarioError(
                    f"{where}: {path} has no effect with {switch}: set {fix}, or leave it "
                    f"at its default {_excerpt(value)}"
                )
    default_altitude = defaults.air.turbulence.altitude_m
    if turbulence.intensity == "custom" and turbulence.altitude_m != default_altitude:
        raise ScenarioError(
            f"{where}: air.turbulence.altitude_m has no effect with intensity custom "
            "(sigma_m_per_s and scale_length_m give the turbulence): leave it at its default "
            f"{default_altitude:g}"
        )


def _check_rotors(scenario, where: str) -> None:
    """scenario.rotors (its model a choice, checked first): thrust above hover, a motor
    lag the steps resolve."""
    rotors = scenario.rotors
    if not rotors.is_limited():
        defaults = RotorParameters()
        for name in ("max_thrust_per_rotor_N", "yaw_torque_per_thrust_m", "motor_time_constant_s"):
            if getattr(rotors, name) != getattr(defaults, name):
                raise ScenarioError(
                    f"{where}: rotors.{name} has no effect with rotors.model ideal: set "
                    "rotors.model: limited, or leave it at its default "
                    f"{getattr(defaults, name):g}"
                )
        return
    if rotors.yaw_torque_per_thrust_m > MAX_YAW_TORQUE_PER_THRUST_M:
        raise ScenarioError(
            f"{where}: rotors.yaw_torque_per_thrust_m must be at most "
            f"{MAX_YAW_TORQUE_PER_THRUST_M:g} m (propellers have 0.01 to 0.03), got "
            f"{rotors.yaw_torque_per_thrust_m:g}"
        )
    hover = scenario.quadrotor.mass_kg * GRAVITY_M_PER_S2 / 4
    if rotors.max_thrust_per_rotor_N <= hover:
        raise ScenarioError(
            f"{where}: rotors.max_thrust_per_rotor_N = {rotors.max_thrust_per_rotor_N:g} N is "
            f"below the hover thrust per rotor, m g / 4 = {hover:.4g} N: the quadrotor "
            "cannot hover"
        )
    tau = rotors.motor_time_constant_s
    if not MIN_MOTOR_TIME_CONSTANT_S <= tau <= MAX_MOTOR_TIME_CONSTANT_S:
        raise ScenarioError(
            f"{where}: rotors.motor_time_constant_s must be in [{MIN_MOTOR_TIME_CONSTANT_S:g}, "
            f"{MAX_MOTOR_TIME_CONSTANT_S:g}] s (brushless motors take 10 to 100 ms), got {tau:g}"
        )


def _check_turbulence(scenario, where: str) -> None:
    """scenario.air.turbulence (its intensity a choice, checked first): its parameters,
    a flow through them."""
    turbulence = scenario.air.turbulence
    name = "air.turbulence"
    custom = turbulence.intensity == "custom"
    for field_name in ("sigma_m_per_s", "scale_length_m"):
        values = list(getattr(turbulence, field_name))
        if custom and len(values) != 3:
            raise ScenarioError(
                f"{where}: {name}.{field_name} must hold 3 numbers (u, v, w) with "
                f"intensity custom, got {len(values)}"
            )
        if not custom and values:
            raise ScenarioError(
                f"{where}: {name}.{field_name} is used only with intensity custom "
                f"(intensity {turbulence.intensity!r} "
                + ("has no turbulence" if not turbulence.is_on() else "derives it from altitude_m")
                + "): leave it empty, []"
            )
    h = turbulence.noise_sample_period_s
    if not MIN_NOISE_PERIOD_S <= h <= 1.0:
        raise ScenarioError(
            f"{where}: {name}.noise_sample_period_s must be in [{MIN_NOISE_PERIOD_S:g}, 1] s "
            f"(a noise sample each period), got {h:g}"
        )
    if not turbulence.is_on():
        return
    if custom:
        sigma, lengths = turbulence.sigma_m_per_s, turbulence.scale_length_m
        if min(sigma) < 0 or max(sigma) > MAX_AIR_SPEED_M_PER_S or max(sigma) == 0:
            raise ScenarioError(
                f"{where}: {name}.sigma_m_per_s must be non-negative, at most "
                f"{MAX_AIR_SPEED_M_PER_S:g} m/s and not all zero (for no turbulence use "
                f"intensity none), got {list(sigma)}"
            )
        if min(lengths) < MIN_POSITIVE:
            raise ScenarioError(
                f"{where}: {name}.scale_length_m must be positive, got {list(lengths)}"
            )
    else:
        low, high = (feet * FOOT_M for feet in LOW_ALTITUDE_RANGE_FT)
        if not low <= turbulence.altitude_m <= high:
            raise ScenarioError(
                f"{where}: {name}.altitude_m must be in [{low:g}, {high:g}] m, the heights of "
                f"MIL-F-8785C's low-altitude model, got {turbulence.altitude_m:g}"
            )
        lengths = low_altitude_parameters(turbulence.intensity, turbulence.altitude_m)
        lengths = lengths.scale_length_m
    air = scenario.air
    mean = np.subtract(air.mean_wind_m_per_s, air.carrier_velocity_m_per_s)
    horizontal = float(np.hypot(mean[0], mean[1]))
    if horizontal < MIN_TURBULENCE_AIRSPEED_M_PER_S:
        raise ScenarioError(
            f"{where}: {name}: the carrier flies through the frozen turbulence field at "
            f"{horizontal:.3g} m/s horizontally (air.mean_wind_m_per_s minus "
            f"air.carrier_velocity_m_per_s); Dryden's model needs at least "
            f"{MIN_TURBULENCE_AIRSPEED_M_PER_S:g} m/s"
        )
    shortest = min(lengths) / air.airspeed()
    if h > shortest / 10:
        raise ScenarioError(
            f"{where}: {name}.noise_sample_period_s = {h:g} s is not white against the "
            f"shortest filter time constant L / V = {shortest:.4g} s: make it at most "
            f"{shortest / 10:.4g} s"
        )


def _check_gusts(scenario, where: str, duration_s: float = None) -> None:
    """Each gust of scenario.air: in the run, built up within it, a direction."""
    airspeed = scenario.air.airspeed()
    run = scenario.duration_s if duration_s is None else duration_s
    for i, gust in enumerate(scenario.air.gusts):
        name = f"air.gusts[{i}]"
        if len(gust.direction) != 3:
            raise ScenarioError(f"{where}: {name}.direction must have 3 numbers")
        if float(np.linalg.norm(gust.direction)) < MIN_POSITIVE:
            raise ScenarioError(f"{where}: {name}.direction must not be zero")
        if not 0 <= gust.start_s < run:
            raise ScenarioError(
                f"{where}: {name}.start_s must be within the run, [0, {run:g}) s, "
                f"got {gust.start_s:g}"
            )
        if not 0 < gust.amplitude_m_per_s <= MAX_AIR_SPEED_M_PER_S:
            raise ScenarioError(
                f"{where}: {name}.amplitude_m_per_s must be in (0, {MAX_AIR_SPEED_M_PER_S:g}] "
                f"m/s, got {gust.amplitude_m_per_s:g}"
            )
        if not gust.length_m >= MIN_POSITIVE:
            raise ScenarioError(f"{where}: {name}.length_m must be positive, got {gust.length_m}")
        if airspeed < MIN_POSITIVE:
            raise ScenarioError(
                f"{where}: {name}: a gust is met by flying through it, and the carrier does not "
                "move through the air (air.carrier_velocity_m_per_s equals air.mean_wind_m_per_s)"
            )
        build_up_s = gust_build_up_s(gust.length_m, airspeed)
        if gust.start_s + build_up_s > run:
            raise ScenarioError(
                f"{where}: {name}.length_m = {gust.length_m:g} m takes {build_up_s:.4g} s to fly "
                f"at {airspeed:.4g} m/s: the gust is longer than the run "
                f"(it starts at {gust.start_s:g} s of a {run:g} s run)"
            )


# The predictive planner's shortest reference period (s; a Python update each)
# and its most forecast steps (each a 25 x 25 matrix exponential's blocks).
MIN_REFERENCE_PERIOD_S = 1e-3
MAX_FORECAST_STEPS = 2000
# Its longest planning period (s): a plan at least once a second (the quadrotor
# crosses the reach in about that; a longer one leaves the arm still for it).
MAX_PLANNING_PERIOD_S = 1.0
# How near a whole multiple of a period a time must be (s).
MULTIPLE_TOLERANCE_S = 1e-9
# A user's own strategy: "package.module:factory" (systems/strategies.py).
_FACTORY_PATH = re.compile(
    r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*$"
)


def is_factory_path(name) -> bool:
    """Whether a strategy name is a user's ``"package.module:factory"``."""
    return isinstance(name, str) and _FACTORY_PATH.match(name) is not None


def _check_strategy(scenario: Scenario, where: str) -> None:
    """The planner and controller names, and the numbers of their parameters."""
    for name, choices in (
        ("arm_planner", ARM_PLANNERS),
        ("quadrotor_controller", QUADROTOR_CONTROLLERS),
    ):
        value = getattr(scenario, name)
        if value not in choices and not is_factory_path(value):
            raise ScenarioError(
                f"{where}: {name} must be one of {list(choices)} or a factory "
                f"'package.module:function', got {_excerpt(value)}"
            )
    design = scenario.integral_controller
    for name in ("Q_xy", "Q_z"):
        weights = getattr(design, name)
        if len(weights) != 3:
            raise ScenarioError(
                f"{where}: integral_controller.{name} must have 3 weights "
                f"[integral, error, rate], got {len(weights)}"
            )
        if min(weights) < 0 or weights[0] < MIN_POSITIVE:
            raise ScenarioError(
                f"{where}: integral_controller.{name} must be non-negative with a positive "
                f"integral weight (LQR needs Q >= 0 and the integral observed), got "
                f"{list(weights)}"
            )
    planner = scenario.predictive_planner
    for name in ("lead_s", "reach_margin_m", "freeze_s"):
        if getattr(planner, name) < 0:
            raise ScenarioError(
                f"{where}: predictive_planner.{name} must be non-negative, "
                f"got {getattr(planner, name):g}"
            )
    for name in ("speed_limit_fraction", "torque_limit_fraction"):
        if getattr(planner, name) > 1:
            raise ScenarioError(
                f"{where}: predictive_planner.{name} must be at most 1 (a fraction of the "
                f"URDF's limit), got {getattr(planner, name):g}"
            )
    if planner.reference_period_s < MIN_REFERENCE_PERIOD_S:
        raise ScenarioError(
            f"{where}: predictive_planner.reference_period_s must be at least "
            f"{MIN_REFERENCE_PERIOD_S:g} s (a Python update each period), got "
            f"{planner.reference_period_s:g}"
        )
    steps = (planner.horizon_s + planner.lead_s) / planner.planning_period_s
    if steps > MAX_FORECAST_STEPS:
        raise ScenarioError(
            f"{where}: predictive_planner.horizon_s and lead_s make {steps:.0f} forecast steps "
            f"of planning_period_s; at most {MAX_FORECAST_STEPS}"
        )
    if planner.lead_s > planner.converge_s / 2:
        raise ScenarioError(
            f"{where}: predictive_planner.lead_s must be at most half its converge_s (past "
            f"it the tip runs back at the quadrotor), got {planner.lead_s:g} and "
            f"{planner.converge_s:g}"
        )
    if planner.planning_period_s > MAX_PLANNING_PERIOD_S:
        raise ScenarioError(
            f"{where}: predictive_planner.planning_period_s must be at most "
            f"{MAX_PLANNING_PERIOD_S:g} s (a plan at least once a second), got "
            f"{planner.planning_period_s:g}"
        )
    if not _whole_multiple(planner.lead_s, planner.planning_period_s):
        # Named by the one the scenario changed (a planning period off the
        # default lead's divisors is the period's fault, not the lead's).
        if planner.planning_period_s != Scenario().predictive_planner.planning_period_s:
            raise ScenarioError(
                f"{where}: predictive_planner.planning_period_s must go into its lead_s a "
                "whole number of times (lead_s a whole multiple of it), got "
                f"{planner.planning_period_s!r} and {planner.lead_s!r}"
            )
        raise ScenarioError(
            f"{where}: predictive_planner.lead_s must be a whole multiple of its "
            f"planning_period_s, got {planner.lead_s!r} and {planner.planning_period_s!r}"
        )
    reach = sum(ARM_LINK_LENGTHS_M[1:])
    if planner.reach_margin_m >= reach / 2:
        raise ScenarioError(
            f"{where}: predictive_planner.reach_margin_m must be below half the arm's reach "
            f"({reach / 2:g} m), got {planner.reach_margin_m:g}"
        )
    if planner.freeze_s >= planner.horizon_s / 2:
        raise ScenarioError(
            f"{where}: predictive_planner.freeze_s must be below half its horizon_s, got "
            f"{planner.freeze_s:g} and {planner.horizon_s:g}"
        )
    if planner.planning_period_s < planner.reference_period_s or not _whole_multiple(
        planner.planning_period_s, planner.reference_period_s
    ):
        raise ScenarioError(
            f"{where}: predictive_planner.planning_period_s must be a whole multiple of its "
            f"reference_period_s, got {planner.planning_period_s!r} and "
            f"{planner.reference_period_s!r}"
        )
    if planner.horizon_s < planner.planning_period_s:
        raise ScenarioError(
            f"{where}: predictive_planner.horizon_s must be at least its planning_period_s, "
            f"got {planner.horizon_s:g} < {planner.planning_period_s:g}"
        )


def _whole_multiple(value: float, period: float) -> bool:
    """Whether ``value`` is a whole number of ``period`` within MULTIPLE_TOLERANCE_S."""
    return abs(value - round(value / period) * period) <= MULTIPLE_TOLERANCE_S


def validate_scenario(scenario: Scenario, where: str = "scenario") -> None:
    """Checks that a scenario is well typed and physically meaningful.

    Every function that runs a scenario calls this, so a Scenario built or
    edited in Python gets the same one-line errors as a YAML file.

    Args:
        scenario: the Scenario.
        where: the source to name in the message (a file, "scenario data").

    Raises:
        ScenarioError: naming ``where`` and the offending field.
    """
    if not isinstance(scenario, Scenario):
        hint = ""
        if isinstance(scenario, (str, bytes, os.PathLike)):
            hint = f" {_excerpt(scenario)}: load it first with LoadScenario(filename=...)"
            hint += " or scenario_from_argument(name)"
        raise ScenarioError(f"{where}: expected a Scenario, got {type(scenario).__name__}{hint}")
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
    if scenario.arm_mount.base_frame is not None:
        # The mount is X_NA, always relative to the carrier frame N (frames.py).
        raise ScenarioError(
            f"{where}: arm_mount.base_frame is not used (the mount is relative to the "
            f"carrier frame N): remove it, got {_excerpt(scenario.arm_mount.base_frame)}"
        )
    if not scenario.arm_mount.IsDeterministic():
        raise ScenarioError(f"{where}: arm_mount must be a fixed pose, not a random one")
    axis = getattr(scenario.arm_mount.rotation.value, "axis", None)
    if axis is not None and not np.linalg.norm(np.asarray(axis, float)) >= MIN_POSITIVE:
        raise ScenarioError(
            f"{where}: arm_mount.rotation.axis must be a vector of length at least "
            f"{MIN_POSITIVE:g}, got {_excerpt(np.asarray(axis, float).tolist())}"
        )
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
    if 0 < rate < scenario.duration_s / MAX_PACED_RUN_S:
        raise ScenarioError(
            f"{where}: simulator_config.target_realtime_rate {rate:g} paces the "
            f"{scenario.duration_s:g} s run to {scenario.duration_s / rate:.3g} s of wall time; "
            f"it must be 0 (as fast as possible) or at least "
            f"{scenario.duration_s / MAX_PACED_RUN_S:.3g} (an hour)"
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
        floor = _POSITIVE_FLOORS.get(name, MIN_POSITIVE)
        if value < floor:
            raise ScenarioError(
                f"{where}: {name} = {value:g} is below the {floor:g} this model is meant for"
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
    if scheme in FIXED_STEP_SCHEMES and scenario.simulator_config.use_error_control:
        raise ScenarioError(
            f"{where}: simulator_config.integration_scheme {scheme} has no error estimate: "
            "it steps at max_step_size "
            f"({scenario.simulator_config.max_step_size:g} s) and ignores the accuracy; set "
            "simulator_config.use_error_control: false, or choose a scheme with error "
            "control (runge_kutta3, runge_kutta5, ...)"
        )
    quadrotor = scenario.quadrotor
    moments = {
        "Ixx_kg_m2": quadrotor.Ixx_kg_m2,
        "Iyy_kg_m2": quadrotor.Iyy_kg_m2,
        "Izz_kg_m2": quadrotor.Izz_kg_m2,
    }
    for name, value in moments.items():
        # A rigid body's principal moments obey the triangle inequality
        # (each at most the sum of the other two; a flat plate, the paper's
        # 0.044 + 0.044 = 0.088, is the limit).  Past it no body has them, and
        # Appendix 1's (Iyy - Izz) q r / Ixx grows without bound.
        others = sum(moments.values()) - value
        if value > others * (1 + 1e-9):
            raise ScenarioError(
                f"{where}: quadrotor.{name} = {value:g} is more than the sum of the other two "
                f"moments of inertia ({others:g}): no rigid body has such moments"
            )
    _check_strategy(scenario, where)
    for name, choices in _CHOICES.items():
        value = _get(scenario, name)
        if value not in choices:
            raise ScenarioError(
                f"{where}: {name} must be one of {list(choices)}, got {_excerpt(value)}"
            )
    air = scenario.air
    if min(air.rotor_drag_per_s) < 0:
        raise ScenarioError(
            f"{where}: air.rotor_drag_per_s must be non-negative (a negative drag pushes "
            f"the quadrotor along its motion), got {list(air.rotor_drag_per_s)}"
        )
    if max(air.rotor_drag_per_s) > MAX_ROTOR_DRAG_PER_S:
        raise ScenarioError(
            f"{where}: air.rotor_drag_per_s must be at most {MAX_ROTOR_DRAG_PER_S:g} 1/s "
            f"(a velocity time constant of {1e3 / MAX_ROTOR_DRAG_PER_S:g} ms; measured "
            f"quadrotors have about 0.3 to 0.6), got {list(air.rotor_drag_per_s)}"
        )
    for name in ("mean_wind_m_per_s", "carrier_velocity_m_per_s"):
        speed = float(np.linalg.norm(getattr(air, name)))
        if speed > MAX_AIR_SPEED_M_PER_S:
            raise ScenarioError(
                f"{where}: air.{name} is {speed:.4g} m/s, more than the "
                f"{MAX_AIR_SPEED_M_PER_S:g} m/s a multicopter recovery is modelled for"
            )
    _check_gusts(scenario, where)
    _check_turbulence(scenario, where)
    if not air.has_drag():
        for name, on in (
            ("gusts have", bool(air.gusts)),
            ("turbulence has", air.turbulence.is_on()),
        ):
            if on:
                raise ScenarioError(
                    f"{where}: air.{name} no effect without drag: set air.rotor_drag_per_s"
                )
        for name in ("mean_wind_m_per_s", "carrier_velocity_m_per_s"):
            if any(value != 0.0 for value in getattr(air, name)):
                raise ScenarioError(
                    f"{where}: air.{name} has no effect without drag: set "
                    "air.rotor_drag_per_s (or give a constant force as wind_force_N)"
                )
    _check_rotors(scenario, where)
    _check_sensing(scenario, where)
    _check_grasp(scenario, where)
    _check_manoeuvres(scenario, where)
    # After the sections' own checks: a bad value is named as bad first.
    _check_unused_settings(scenario, where)
    if scenario.quadrotor.Jr_kg_m2 < 0:
        raise ScenarioError(f"{where}: quadrotor.Jr_kg_m2 must be non-negative")
    if not 0 < scenario.cascade_gains.min_cos_tilt < 1:
        raise ScenarioError(f"{where}: cascade_gains.min_cos_tilt must be in (0, 1)")
    if config.max_step_size < MIN_STEP_S or scenario.log_period_s < MIN_STEP_S:
        raise ScenarioError(
            f"{where}: simulator_config.max_step_size and log_period_s must be at least "
            f"{MIN_STEP_S:g} s, got {config.max_step_size:g} and {scenario.log_period_s:g}"
        )
    if config.max_step_size < MIN_MAX_STEP_S:
        steps = scenario.duration_s / config.max_step_size
        raise ScenarioError(
            f"{where}: simulator_config.max_step_size must be at least {MIN_MAX_STEP_S:g} s: "
            f"{config.max_step_size:g} s makes the {scenario.duration_s:g} s run "
            f"{steps:.3g} steps at least (hours here)"
        )
    samples = scenario.duration_s / scenario.log_period_s
    if samples > MAX_LOG_SAMPLES:
        raise ScenarioError(
            f"{where}: duration_s / log_period_s = {samples:.7g} logged samples, more than the "
            f"{MAX_LOG_SAMPLES:g} a run keeps in memory"
        )
    if scenario.log_period_s > scenario.duration_s:
        raise ScenarioError(f"{where}: log_period_s must not exceed duration_s")
    kinematics = ArmKinematics()
    distance = kinematics.distance_from_shoulder(X_NA, scenario.rally_point_m)
    # The arm engages when the quadrotor enters its reach (the planner's
    # witness), and a quadrotor settles onto its rally point from outside: a
    # rally point on the boundary is never entered.  So it must lie inside by
    # the capture radius, which the quadrotor then crosses in finite time.
    inner = kinematics.reach - scenario.capture_radius_m
    if distance > kinematics.reach:
        raise ScenarioError(
            f"{where}: rally_point_m {list(scenario.rally_point_m)} is out of the arm's "
            f"reach: {distance:.3f} m from the shoulder, reach {kinematics.reach:.3f} m"
        )
    if distance > inner:
        raise ScenarioError(
            f"{where}: rally_point_m {list(scenario.rally_point_m)} is {distance:.3f} m from "
            f"the shoulder, on the edge of the arm's {kinematics.reach:.3f} m reach: the arm "
            "engages only once the quadrotor is inside it, so the rally point must be at "
            f"least capture_radius_m ({scenario.capture_radius_m:g} m) inside, at most "
            f"{max(inner, 0.0):.3f} m from the shoulder"
        )
