"""LoadScenario: scenarios from shipped names, files and inline YAML, in layers."""

import copy
from importlib import resources
from pathlib import Path

from pydrake.common.yaml import yaml_load_typed

from recovery_drake.scenario.schema import Scenario, ScenarioError
from recovery_drake.scenario.validation import (
    MAX_DOCUMENT_CHARACTERS,
    check_yaml_types,
    validate_scenario,
)

PAPER_SCENARIO = "paper"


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


def read_text(path: Path, noun: str = "scenario") -> str:
    if path.is_dir():
        raise ScenarioError(f"{path}: is a folder, not a {noun} file")
    if not path.exists():
        raise ScenarioError(f"{path}: {noun} file not found")
    if not path.is_file():
        raise ScenarioError(f"{path}: is not a regular file")
    # Read no more than the longest document validation accepts could take
    # (4 bytes a character in UTF-8), so a huge file costs no memory.
    limit = 4 * MAX_DOCUMENT_CHARACTERS
    try:
        with path.open("rb") as file:
            data = file.read(limit + 1)
    except OSError as error:
        raise ScenarioError(f"{path}: cannot read the {noun}: {error.strerror}") from None
    if len(data) > limit:
        raise ScenarioError(f"{path}: the {noun} is larger than the {limit} bytes it may take")
    try:
        return data.decode()
    except UnicodeDecodeError as error:
        raise ScenarioError(f"{path}: cannot read the {noun}: {error}") from None


def _load_layer(text: str, where: str, defaults: Scenario) -> Scenario:
    check_yaml_types(text, where=where)
    try:
        return yaml_load_typed(schema=Scenario, data=text, defaults=defaults)
    except Exception as error:  # Drake raises RuntimeError; yaml.YAMLError too.
        message = " ".join(str(error).split())
        if len(message) > _MAX_LOADER_MESSAGE:
            message = message[:_MAX_LOADER_MESSAGE] + "..."
        raise ScenarioError(f"{where}: {message}") from None


# Drake's loader's messages, which may quote the document, are cut to this.
_MAX_LOADER_MESSAGE = 200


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

    Args:
        filename: a scenario YAML file.
        data: scenario YAML text.
        scenario_name: a shipped scenario, e.g. ``"paper"``.
        defaults: the Scenario the layers are read onto (validated first).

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
        layers.append((str(path), _load_layer(read_text(path), str(path), layers[-1][1])))
    if filename is not None:
        if not isinstance(filename, (str, Path)):
            raise ScenarioError(f"filename must be a path, got {type(filename).__name__}")
        path = Path(filename)
        layers.append((str(path), _load_layer(read_text(path), str(path), layers[-1][1])))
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
