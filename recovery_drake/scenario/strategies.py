"""The named recovery strategies: each is the scenario fields it sets.

A strategy is an arm planner and a quadrotor controller (``arm_planner``,
``quadrotor_controller``; systems/strategies.py builds them).  ``recovery-drake
compare`` runs one sweep's samples under several, and a sweep spec's
``strategy`` applies one to its base scenario.
"""

import dataclasses

from recovery_drake.scenario.schema import Scenario, ScenarioError

STRATEGIES = {
    # The paper: the IK of the current position once in reach, eqs 13-15.
    "paper": {"arm_planner": "paper", "quadrotor_controller": "cascade"},
    # The paper's planner with the integral controller (disturbance rejection alone).
    "integral": {"arm_planner": "paper", "quadrotor_controller": "integral"},
    # The intercept planned on the forecast path, with the integral controller.
    "predictive": {"arm_planner": "predictive", "quadrotor_controller": "integral"},
}


def strategy_names() -> tuple:
    return tuple(STRATEGIES)


def check_strategy_name(name, where: str = "strategy") -> None:
    if name not in STRATEGIES:
        raise ScenarioError(f"{where} must be one of {list(STRATEGIES)}, got {name!r}")


def strategy_fields(name: str) -> dict:
    """The scenario fields a named strategy sets."""
    check_strategy_name(name)
    return dict(STRATEGIES[name])


def apply_strategy(scenario: Scenario, name: str) -> Scenario:
    """The scenario with a named strategy's fields set (a new Scenario)."""
    check_strategy_name(name)
    return dataclasses.replace(scenario, **STRATEGIES[name])
