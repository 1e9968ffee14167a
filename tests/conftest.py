"""Shared fixtures: one paper run per test session (it takes about 2 s)."""

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def paper_scenario():
    from recovery_drake.scenario import LoadScenario

    return LoadScenario(scenario_name="paper")


@pytest.fixture(scope="session")
def paper_run(paper_scenario):
    from recovery_drake.systems.simulation import run_scenario

    return run_scenario(paper_scenario)


@pytest.fixture(scope="session")
def paper_summary(paper_run):
    from recovery_drake.report.summary import summarize

    return summarize(paper_run)
