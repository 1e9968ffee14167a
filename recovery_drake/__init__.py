"""recovery_drake: UAV recovery by a robot arm beneath a carrier (Jiang et al. 2019) in Drake.

The public API, in the order a script uses it::

    from recovery_drake import LoadScenario, MakeRecoveryDiagram, MakeSimulator, run_scenario

    scenario = LoadScenario(scenario_name="paper")
    diagram = MakeRecoveryDiagram(scenario)
    simulator = MakeSimulator(diagram, scenario)
    simulator.AdvanceTo(scenario.duration_s)

The layers (docs/ARCHITECTURE.md): ``model`` (pure equations) < ``scenario`` <
``visualization`` < ``systems`` < ``analysis`` < ``report`` < ``cli``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("recovery_drake")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

from recovery_drake.scenario import (  # noqa: E402
    LoadScenario,
    Scenario,
    ScenarioError,
    scenario_to_yaml,
    validate_scenario,
)
from recovery_drake.systems.diagrams import (  # noqa: E402
    MakeArmControlDiagram,
    MakeQuadrotorControlDiagram,
    MakeRecoveryDiagram,
    SetInitialConditions,
)
from recovery_drake.systems.divergence import SimulationDiverged  # noqa: E402
from recovery_drake.systems.simulation import (  # noqa: E402
    MakeSimulationDiagram,
    RunResult,
    run_scenario,
)
from recovery_drake.systems.simulator import MakeSimulator, advance  # noqa: E402

__all__ = [
    "LoadScenario",
    "MakeArmControlDiagram",
    "MakeQuadrotorControlDiagram",
    "MakeRecoveryDiagram",
    "MakeSimulationDiagram",
    "MakeSimulator",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "SetInitialConditions",
    "SimulationDiverged",
    "__version__",
    "advance",
    "run_scenario",
    "scenario_to_yaml",
    "validate_scenario",
]
