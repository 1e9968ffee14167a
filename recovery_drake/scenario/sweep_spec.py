"""Sweep specifications: which scenario fields vary, and how (issue: Monte Carlo sweeps).

A spec names a base scenario and the fields to vary by their path in the
Scenario (``quadrotor_initial_state.position_m[0]``, ``air.turbulence.intensity``),
each with a distribution (uniform, normal, log_uniform, choice) sampled
``samples`` times, or a grid.  Sample ``index`` is drawn from
``SeedSequence([seed, index])`` alone, so any sample's scenario is regenerated
from (seed, index) whatever ran before it, and on any worker.
"""

import dataclasses
import math
import re
import typing
from copy import deepcopy
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_load_typed

from recovery_drake.scenario.loading import (
    LoadScenario,
    read_text,
    scenarios_directory,
    shipped_scenario_names,
)
from recovery_drake.scenario.schema import FieldsOnly, Scenario, ScenarioError
from recovery_drake.scenario.strategies import (
    apply_strategy,
    check_strategy_name,
    strategy_fields,
)
from recovery_drake.scenario.validation import (
    MAX_MAGNITUDE,
    check_yaml_types,
    read_yaml_document,
    validate_scenario,
)

DISTRIBUTIONS = ("uniform", "normal", "log_uniform", "choice", "grid")
# The largest sweep one spec describes (samples times the grid's points).
MAX_SAMPLES = 10_000_000


@dataclasses.dataclass
class SweepParameter(FieldsOnly):
    """One varied field: its path in the Scenario and its distribution."""

    path: str = ""
    # DISTRIBUTIONS; given explicitly (there is no default).
    distribution: str = ""
    low: float = math.nan
    high: float = math.nan
    mean: float = math.nan
    std: float = math.nan
    # choice and grid: the values, as YAML scalars of the field's type.
    values: typing.List[str] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class SweepSpec(FieldsOnly):
    """A sweep: the base scenario, the varied fields, the number of samples, the seed."""

    base: str = "paper"
    samples: int = 1
    seed: int = 0
    parameters: typing.List[SweepParameter] = dataclasses.field(default_factory=list)
    # End each sample's run once its outcome is decided: without a gripper
    # at its capture; with one once held and stowed, with no prescribed gust
    # or manoeuvre left and no turbulence (its closest approach and joint
    # torques are then those until there); false runs every sample for the
    # scenario's duration.
    stop_at_capture: bool = True
    # A named strategy (scenario/strategies.py) applied to the base scenario,
    # or "" for the base's own planner and controller.
    strategy: str = ""


_STEP = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


def _parse_path(path: str, where: str = "sweep spec") -> list:
    """``a.b[0].c`` as [("a", []), ("b", [0]), ("c", [])]; ScenarioError if malformed."""
    if not isinstance(path, str) or not path:
        raise ScenarioError(f"{where}: a parameter path must name a field, got {path!r}")
    steps = []
    for part in path.split("."):
        match = _STEP.fullmatch(part)
        if match is None:
            raise ScenarioError(f"{where}: {path!r} is not a field path")
        steps.append((match.group(1), [int(i) for i in re.findall(r"\d+", match.group(2))]))
    return steps


def _field_names(value) -> set:
    """The fields of a dataclass, or of a pydrake schema class (SimulatorConfig,
    Transform), which list theirs in ``__fields__``; none for anything else."""
    if dataclasses.is_dataclass(value):
        return {f.name for f in dataclasses.fields(value)}
    return {f.name for f in getattr(type(value), "__fields__", ())}


def _get(scenario: Scenario, path: str, where: str = "sweep spec"):
    value = scenario
    for name, indices in _parse_path(path, where):
        if name not in _field_names(value):
            raise ScenarioError(f"{where}: the scenario has no field {path!r}")
        value = getattr(value, name)
        for index in indices:
            if not isinstance(value, (list, tuple, np.ndarray)) or not 0 <= index < len(value):
                raise ScenarioError(f"{where}: {path!r} has no element [{index}]")
            value = value[index]
    if isinstance(value, np.floating):
        return float(value)
    return value


def _replaced(value, name: str, new):
    """A copy of a dataclass or schema-class value with field ``name`` set to ``new``."""
    if dataclasses.is_dataclass(value):
        return dataclasses.replace(value, **{name: new})
    copy = deepcopy(value)
    setattr(copy, name, new)
    return copy


def _with(value, steps: list, new):
    """A copy of ``value`` with the field at ``steps`` set to ``new``."""
    if not steps:
        return new
    (name, indices), rest = steps[0], steps[1:]
    return _replaced(value, name, _with_items(getattr(value, name), indices, rest, new))


def _with_items(value, indices: list, rest: list, new):
    """``value`` (a list, for each index) with element ``indices`` replaced."""
    if not indices:
        return _with(value, rest, new)
    items = list(value)
    items[indices[0]] = _with_items(items[indices[0]], indices[1:], rest, new)
    return items


def with_field(scenario: Scenario, path: str, new) -> Scenario:
    """The scenario with the field at ``path`` set to ``new`` (not validated)."""
    _get(scenario, path)  # names a missing field
    return _with(scenario, _parse_path(path), new)


# A choice's or grid's number as YAML writes one: no "1_0", no "0x10", no "inf".
_NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")


def _typed(text: str, like, where: str):
    """A choice or grid value (YAML scalar text) as the type of the field it sets."""
    if isinstance(like, bool):
        raise ScenarioError(f"{where}: a yes/no field cannot be swept")
    if isinstance(like, (int, float)):
        text = text.strip()
        if isinstance(like, int) and _INTEGER.fullmatch(text):
            value = int(text)  # exactly: float() would round past 2^53
            if abs(value) > 2**63 - 1:
                raise ScenarioError(f"{where}: {text!r} is out of range")
            return value
        if not _NUMBER.fullmatch(text):
            raise ScenarioError(f"{where}: {text!r} is not a number")
        value = float(text)
        if not math.isfinite(value) or abs(value) > MAX_MAGNITUDE:
            raise ScenarioError(f"{where}: {text!r} is not a number up to {MAX_MAGNITUDE:g}")
        if isinstance(like, int):
            if value != int(value):
                raise ScenarioError(f"{where}: {text!r} is not a whole number")
            return int(value)
        return value
    if isinstance(like, str):
        return text
    raise ScenarioError(f"{where}: only a number or a named choice can be swept")


# The fields each distribution takes; the others must be left out.
_TAKES = {
    "uniform": ("low", "high"),
    "log_uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "choice": ("values",),
    "grid": ("values",),
}


def _check_parameter(parameter: SweepParameter, base: Scenario, where: str) -> None:
    if not isinstance(parameter, SweepParameter):
        raise ScenarioError(f"{where}: must be a SweepParameter, got {type(parameter).__name__}")
    like = _get(base, parameter.path, f"{where}.path")
    kind = parameter.distribution
    if kind not in DISTRIBUTIONS:
        raise ScenarioError(
            f"{where}.distribution must be one of {list(DISTRIBUTIONS)}, got {kind!r}"
        )
    for name in ("low", "high", "mean", "std"):
        value = getattr(parameter, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScenarioError(f"{where}.{name} must be a number, got {value!r}")
        if name not in _TAKES[kind] and not math.isnan(value):
            raise ScenarioError(
                f"{where}.{name}: a {kind} distribution takes {' and '.join(_TAKES[kind])} only"
            )
    if kind not in ("choice", "grid") and parameter.values:
        raise ScenarioError(f"{where}.values: a {kind} distribution takes no values")
    if kind in ("choice", "grid"):
        if not parameter.values:
            raise ScenarioError(f"{where}.values must list at least one value")
        for value in parameter.values:
            typed = _typed(str(value), like, f"{where}.values")
            # A value that no scenario accepts ("extreme", a negative seed) is
            # refused now, not found in every row.
            validate_scenario(
                with_field(base, parameter.path, typed), where=f"{where}.values {value!r}"
            )
        return
    if isinstance(like, str) or not isinstance(like, (int, float)) or isinstance(like, bool):
        raise ScenarioError(
            f"{where}: {parameter.path} is not a number; sweep it with choice or grid"
        )
    if kind == "normal":
        mean, std = parameter.mean, parameter.std
        if not (math.isfinite(mean) and math.isfinite(std)):
            raise ScenarioError(f"{where}: a normal distribution needs a finite mean and std")
        if std < 0:
            raise ScenarioError(f"{where}.std must be non-negative, got {std:g}")
        if abs(mean) > MAX_MAGNITUDE or std > MAX_MAGNITUDE:
            raise ScenarioError(f"{where}: mean and std must be at most {MAX_MAGNITUDE:g}")
        return
    low, high = parameter.low, parameter.high
    if not (math.isfinite(low) and math.isfinite(high)):
        raise ScenarioError(f"{where}: a {kind} distribution needs low and high")
    if max(abs(low), abs(high)) > MAX_MAGNITUDE:
        raise ScenarioError(f"{where}: low and high must be within +-{MAX_MAGNITUDE:g}")
    if low > high:
        raise ScenarioError(f"{where}: low = {low:g} is above high = {high:g}")
    if kind == "log_uniform" and low <= 0:
        raise ScenarioError(f"{where}: a log_uniform distribution needs low > 0, got {low:g}")
    # Both ends on the base: a range no sample of which could run (a seed
    # drawn over [-10, -1]) is refused now, not found in every row.
    for name, end in (("low", low), ("high", high)):
        value = int(end) if isinstance(like, int) else float(end)
        validate_scenario(with_field(base, parameter.path, value), where=f"{where}.{name} {end:g}")


def grid_points(spec: SweepSpec) -> int:
    """The number of points of the spec's grid (1 without grid parameters)."""
    return math.prod(len(p.values) for p in spec.parameters if p.distribution == "grid")


def sample_count(spec: SweepSpec) -> int:
    """How many samples the sweep has: ``samples`` at each point of its grid."""
    return spec.samples * grid_points(spec)


def sweeps_directory() -> Path:
    """Where the shipped sweep specs live."""
    return scenarios_directory() / "sweeps"


def shipped_sweep_names() -> tuple:
    """The shipped sweep specs' names (``--spec paper_start_box``)."""
    return tuple(sorted(path.stem for path in sweeps_directory().glob("*.yaml")))


class _QuotingDumper(yaml.SafeDumper):
    """Writes every string double-quoted, so that "1e-4" stays text."""


_QuotingDumper.add_representer(
    str, lambda dumper, text: dumper.represent_scalar("tag:yaml.org,2002:str", text, style='"')
)


def _values_as_text(data: str) -> str:
    """The spec with its choice and grid values written as quoted text
    (``values: [0.04, 1e-4]`` as ``["0.04", "1e-4"]``): SweepParameter.values
    holds YAML scalars of any field's type, as strings.  Anything unusual is
    left to the typed loader to report."""
    try:
        document = read_yaml_document(data)
    except (yaml.YAMLError, ScenarioError, ValueError):
        return data  # the typed loader names what is wrong
    parameters = document.get("parameters") if isinstance(document, dict) else None
    changed = False
    for parameter in parameters if isinstance(parameters, list) else ():
        values = parameter.get("values") if isinstance(parameter, dict) else None
        if isinstance(values, list) and all(
            isinstance(v, (str, int, float)) and not isinstance(v, bool) for v in values
        ):
            parameter["values"] = [v if isinstance(v, str) else repr(v) for v in values]
            changed = True
    return yaml.dump(document, Dumper=_QuotingDumper, sort_keys=False) if changed else data


def LoadSweepSpec(*, filename=None, data: str = None) -> SweepSpec:
    """Loads and checks a sweep spec from a YAML file, YAML text, or both.

    ``filename`` may name a shipped spec (shipped_sweep_names()).  A base
    scenario file named by a relative path in the file is found beside it.
    With both, ``data`` is read over the file: each key it sets replaces the
    file's (a list, such as ``parameters``, as a whole), as LoadScenario
    layers a scenario.

    Raises:
        ScenarioError: a malformed spec, an unknown field path, a distribution
            with low > high, samples < 1, a base scenario that does not load.
    """
    if filename is None and data is None:
        raise ScenarioError("sweep spec: give a file, YAML text, or both")
    if filename is not None and not isinstance(filename, (str, Path)):
        raise ScenarioError(f"sweep spec: filename must be a path, got {filename!r}")
    if data is not None and not isinstance(data, str):
        raise ScenarioError(f"sweep spec: data must be YAML text, got {type(data).__name__}")
    spec, where = None, "sweep spec"
    if filename is not None:
        if str(filename) in shipped_sweep_names():
            filename = sweeps_directory() / f"{filename}.yaml"
        where = str(filename)
        spec = _load_layer(read_text(Path(filename), noun="sweep spec"), where, None)
        if (
            spec.base not in shipped_scenario_names()
            and spec.base
            and not Path(spec.base).is_absolute()
        ):
            spec.base = str(Path(filename).resolve().parent / spec.base)
    if data is not None:
        where = "sweep spec" if filename is None else f"{filename} with the given data"
        spec = _load_layer(data, "sweep spec data" if filename is not None else where, spec)
    check_sweep_spec(spec, where)
    return spec


def _load_layer(text: str, where: str, defaults) -> SweepSpec:
    """A spec read from YAML text over ``defaults`` (None: SweepSpec's own)."""
    text = _values_as_text(text)
    check_yaml_types(text, where, schema=SweepSpec, noun="sweep spec")
    try:
        if defaults is None:
            return yaml_load_typed(schema=SweepSpec, data=text)
        return yaml_load_typed(schema=SweepSpec, data=text, defaults=defaults)
    except Exception as error:  # Drake raises RuntimeError; yaml.YAMLError too.
        message = " ".join(str(error).split())
        raise ScenarioError(f"{where}: {message[:200]}") from None


def check_sweep_spec(spec: SweepSpec, where: str = "sweep spec") -> None:
    """Raises ScenarioError, naming the field, for a spec that cannot run."""
    if not isinstance(spec, SweepSpec):
        raise ScenarioError(f"{where}: must be a SweepSpec, got {type(spec).__name__}")
    for name, kind in (
        ("samples", int),
        ("seed", int),
        ("base", str),
        ("stop_at_capture", bool),
        ("strategy", str),
    ):
        value = getattr(spec, name)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise ScenarioError(f"{where}: {name} must be a {kind.__name__}, got {value!r}")
    if spec.samples < 1:
        raise ScenarioError(f"{where}: samples must be at least 1, got {spec.samples}")
    if not 0 <= spec.seed <= 2**63 - 1:
        raise ScenarioError(f"{where}: seed must be in [0, 2^63 - 1], got {spec.seed}")
    if not isinstance(spec.parameters, list):
        raise ScenarioError(f"{where}: parameters must be a list, got {spec.parameters!r}")
    if spec.strategy:
        check_strategy_name(spec.strategy, f"{where}: strategy")
        drawn = [
            p.path
            for p in spec.parameters
            if isinstance(p, SweepParameter) and p.path in strategy_fields(spec.strategy)
        ]
        if drawn:
            raise ScenarioError(
                f"{where}: parameters vary {', '.join(drawn)}, which strategy "
                f"{spec.strategy!r} sets: a sample would not run the strategy named"
            )
    try:
        base = base_scenario(spec)
    except ScenarioError as error:
        raise ScenarioError(f"{where}: base: {error}") from None
    paths = set()
    for i, parameter in enumerate(spec.parameters):
        name = f"{where}: parameters[{i}]"
        _check_parameter(parameter, base, name)
        if parameter.path in paths:
            raise ScenarioError(f"{name}.path {parameter.path!r} is varied twice")
        paths.add(parameter.path)
    if sample_count(spec) > MAX_SAMPLES:
        raise ScenarioError(
            f"{where}: {sample_count(spec)} samples (samples x grid points) is more than "
            f"{MAX_SAMPLES}"
        )


def base_scenario(spec: SweepSpec) -> Scenario:
    """The spec's base scenario (a shipped name or a scenario file) with its
    strategy applied, validated."""
    if spec.base in shipped_scenario_names():
        base = LoadScenario(scenario_name=spec.base)
    elif not spec.base:
        raise ScenarioError("must name a shipped scenario or a scenario file, got ''")
    else:
        base = LoadScenario(filename=Path(spec.base))
    if spec.strategy:
        base = apply_strategy(base, spec.strategy)
        validate_scenario(base)
    return base


def _draw(parameter: SweepParameter, rng: np.random.Generator, grid_value, like):
    kind = parameter.distribution
    if kind == "grid":
        return _typed(grid_value, like, parameter.path)
    if kind == "choice":
        return _typed(parameter.values[rng.integers(len(parameter.values))], like, parameter.path)
    if kind == "uniform":
        value = rng.uniform(parameter.low, parameter.high)
    elif kind == "log_uniform":
        value = math.exp(rng.uniform(math.log(parameter.low), math.log(parameter.high)))
    else:
        value = rng.normal(parameter.mean, parameter.std)
    return int(round(value)) if isinstance(like, int) else float(value)


def sample_values(spec: SweepSpec, index: int, base: Scenario = None) -> dict:
    """The varied fields' values of sample ``index``, by path, from (seed, index) alone.

    The grid's point is ``index // samples``; the draws come from
    ``SeedSequence([seed, index])``, the parameters' in their order.  The
    sample's own ``random_seed`` (turbulence, sensor noise) comes from the
    same sequence, unless a parameter sets it.
    """
    if not 0 <= index < sample_count(spec):
        raise ScenarioError(f"sweep: sample index {index} is not in [0, {sample_count(spec)})")
    base = base_scenario(spec) if base is None else base
    sequence = np.random.SeedSequence([spec.seed, index])
    rng = np.random.default_rng(sequence)
    point = index // spec.samples
    values = {}
    for parameter in spec.parameters:
        grid_value = None
        if parameter.distribution == "grid":
            point, position = divmod(point, len(parameter.values))
            grid_value = parameter.values[position]
        values[parameter.path] = _draw(parameter, rng, grid_value, _get(base, parameter.path))
    if "random_seed" not in values:
        values["random_seed"] = int(sequence.generate_state(1, np.uint64)[0] >> np.uint64(1))
    return values


def sample_scenario(spec: SweepSpec, index: int, base: Scenario = None) -> Scenario:
    """Sample ``index``'s scenario, validated (ScenarioError names the field)."""
    base = base_scenario(spec) if base is None else base
    return scenario_with_values(base, sample_values(spec, index, base), index)


def scenario_with_values(base: Scenario, values: dict, index: int) -> Scenario:
    """``base`` with sample ``index``'s values (sample_values) set, validated."""
    scenario = base
    for path, value in values.items():
        scenario = with_field(scenario, path, value)
    validate_scenario(scenario, where=f"sweep sample {index}")
    return scenario
