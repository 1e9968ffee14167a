"""recovery_drake: UAV recovery by a robot arm beneath a carrier (Jiang et al. 2019) in Drake.

The public API, in the order a script uses it::

    from recovery_drake import LoadScenario, MakeRecoveryDiagram, MakeSimulator, run_scenario

    scenario = LoadScenario(scenario_name="paper")
    diagram = MakeRecoveryDiagram(scenario)
    simulator = MakeSimulator(diagram, scenario)
    simulator.AdvanceTo(scenario.duration_s)

The layers (docs/ARCHITECTURE.md): ``model`` (pure equations) < ``scenario`` <
``visualization`` < ``systems`` < ``analysis`` < ``report`` < ``sweep`` < ``cli``.
"""

from importlib import import_module

# The public API, re-exported lazily (PEP 562): ``import recovery_drake.cli``
# or ``recovery_drake.__version__`` does not import Drake, so the command line
# starts fast and handles a Ctrl+C during the import.
_EXPORTS = {
    "LoadScenario": "recovery_drake.scenario",
    "Scenario": "recovery_drake.scenario",
    "ScenarioError": "recovery_drake.scenario",
    "scenario_to_yaml": "recovery_drake.scenario",
    "validate_scenario": "recovery_drake.scenario",
    "MakeArmControlDiagram": "recovery_drake.systems.diagrams",
    "MakeQuadrotorControlDiagram": "recovery_drake.systems.diagrams",
    "MakeRecoveryDiagram": "recovery_drake.systems.diagrams",
    "SetInitialConditions": "recovery_drake.systems.diagrams",
    "SimulationDiverged": "recovery_drake.systems.divergence",
    "MakeSimulationDiagram": "recovery_drake.systems.simulation",
    "RunResult": "recovery_drake.systems.simulation",
    "run_scenario": "recovery_drake.systems.simulation",
    "MakeSimulator": "recovery_drake.systems.simulator",
    "advance": "recovery_drake.systems.simulator",
    "WallTimeExceeded": "recovery_drake.systems.simulator",
    "LoadSweepSpec": "recovery_drake.scenario.sweep_spec",
    "SweepSpec": "recovery_drake.scenario.sweep_spec",
    "load_sweep": "recovery_drake.sweep.engine",
    "run_sweep": "recovery_drake.sweep.engine",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    if name == "__version__":
        # Lazily too: importlib.metadata takes tens of milliseconds, which the
        # command line's first lines (recovery_drake._entry) must not wait for.
        from recovery_drake._version import __version__

        globals()["__version__"] = __version__
        return __version__
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'recovery_drake' has no attribute {name!r}")


def __dir__():
    return __all__
