"""DiagramCache: one diagram per structure, reused for runs that differ only in
what MakeSimulator sets in the Context (the initial state, the seed ...)."""

import numpy as np
import pytest

from recovery_drake import LoadScenario, ScenarioError, run_scenario
from recovery_drake.systems.simulation import DiagramCache

PAPER = LoadScenario(scenario_name="paper")


def _started_at(x: float, seed: int = 1):
    return LoadScenario(
        scenario_name="paper",
        data=f"quadrotor_initial_state: {{position_m: [{x}, 2.0, 3.0]}}\nrandom_seed: {seed}\n",
    )


def test_a_reused_diagram_runs_bit_for_bit_as_a_new_one():
    cache = DiagramCache()
    first = run_scenario(_started_at(2.2), 7.0, diagram_cache=cache)
    second = run_scenario(_started_at(2.9, seed=5), 7.0, diagram_cache=cache)
    assert cache.builds == 1 and first.diagram is second.diagram
    alone = run_scenario(_started_at(2.9, seed=5), 7.0)
    assert alone.diagram is not second.diagram
    np.testing.assert_array_equal(second.quadrotor_state, alone.quadrotor_state)
    np.testing.assert_array_equal(second.arm_state, alone.arm_state)
    assert second.outcome == alone.outcome == "captured"
    assert second.capture_time_s == alone.capture_time_s
    assert first.quadrotor_state[0, 6] == 2.2 and second.quadrotor_state[0, 6] == 2.9


def test_a_different_structure_builds_its_own_and_the_oldest_goes():
    cache = DiagramCache(size=2)
    run_scenario(PAPER, 1.0, diagram_cache=cache)
    run_scenario(
        LoadScenario(scenario_name="paper", data="wind_force_N: [0.1, 0, 0]\n"),
        1.0,
        diagram_cache=cache,
    )
    assert cache.builds == 2 and len(cache) == 2
    run_scenario(
        LoadScenario(scenario_name="paper", data="capture_radius_m: 0.04\n"),
        1.0,
        diagram_cache=cache,
    )
    assert cache.builds == 3 and len(cache) == 2
    # The paper's structure was the oldest: it is built again.
    run_scenario(PAPER, 1.0, diagram_cache=cache)
    assert cache.builds == 4


def test_bad_uses_are_one_line_errors():
    with pytest.raises(ValueError, match="size must be a whole number of at least 1"):
        DiagramCache(size=0)
    with pytest.raises(ScenarioError, match="diagram_cache must be a DiagramCache"):
        run_scenario(PAPER, 1.0, diagram_cache={})


def test_the_filter_and_the_outcome_take_each_runs_own_start():
    """With estimated sensing the filter's first estimate is drawn about the
    run's own start, and the outcome's flown-away distance is the run's own:
    a reused diagram gives what a new one gives."""
    cache = DiagramCache()
    sensing = "sensing: {model: estimated}\n"
    starts = ("[2.657, 2.0, 3.0]", "[-1.5, 1.0, 2.0]")
    for position in starts:
        scenario = LoadScenario(
            scenario_name="paper",
            data=sensing + f"quadrotor_initial_state: {{position_m: {position}}}\n",
        )
        reused = run_scenario(scenario, 4.0, diagram_cache=cache)
        alone = run_scenario(scenario, 4.0)
        np.testing.assert_array_equal(reused.signals["estimate"], alone.signals["estimate"])
        np.testing.assert_array_equal(reused.quadrotor_state, alone.quadrotor_state)
    assert cache.builds == 1
    # The first estimate is within a few sigma (1 m) of the second start.
    assert np.linalg.norm(reused.signals["estimate"][0, 0:3] - [-1.5, 1.0, 2.0]) < 4.0


def test_a_diagram_runs_only_its_own_arm_start():
    """The planner holds the arm's initial pose until the entry: a different
    one is a different diagram, and MakeSimulator refuses it in one line."""
    from recovery_drake import MakeRecoveryDiagram, MakeSimulator

    other = LoadScenario(scenario_name="paper", data="arm_initial_positions_rad: [0.2, 0, 0]\n")
    with pytest.raises(
        ScenarioError,
        match="differs from the one the diagram was built from in arm_initial_positions_rad",
    ):
        MakeSimulator(MakeRecoveryDiagram(PAPER), other)
    cache = DiagramCache()
    run_scenario(PAPER, 1.0, diagram_cache=cache)
    run_scenario(other, 1.0, diagram_cache=cache)
    assert cache.builds == 2


def test_a_users_strategy_is_built_for_every_run():
    """A user's factory gets the whole scenario (its start too) and may build
    it in: its diagrams are never reused."""
    cache = DiagramCache()
    scenario = LoadScenario(
        scenario_name="paper",
        data="quadrotor_controller: tests.strategy_examples:hover_controller\n",
    )
    first = run_scenario(scenario, 1.0, diagram_cache=cache)
    second = run_scenario(scenario, 1.0, diagram_cache=cache)
    assert cache.builds == 2 and len(cache) == 0 and first.diagram is not second.diagram


def test_realistic_samples_of_other_wind_turbulence_and_camera_share_a_fused_diagram():
    """What realistic_disturbances varies but the satellite's latency (the
    mean wind, the turbulence's intensity, the camera's noise, and here the
    satellite's grade too) is a Context value of the fused build: its samples
    run on one diagram, each bit for bit as on its own."""
    windy = LoadScenario(
        scenario_name="realistic",
        data="random_seed: 7\nair: {mean_wind_m_per_s: [3.0, -0.4, 0.0], "
        "turbulence: {intensity: moderate}}\nsensing: {vision: {sigma_m: 0.015}}\n",
    )
    calm = LoadScenario(
        scenario_name="realistic",
        data="random_seed: 8\nair: {mean_wind_m_per_s: [0.6, 2.2, 0.0]}\n"
        "sensing: {vision: {sigma_m: 0.003}, satellite: {grade: standard}}\n",
    )
    cache = DiagramCache()
    assert cache.structure(windy) == cache.structure(calm)
    shared = [run_scenario(s, 10.0, diagram_cache=cache) for s in (windy, calm)]
    assert cache.builds == 1 and shared[0].diagram is shared[1].diagram
    for reused, scenario in zip(shared, (windy, calm), strict=True):
        alone = run_scenario(scenario, 10.0)
        np.testing.assert_array_equal(reused.trajectory_table(), alone.trajectory_table())
    # The two runs differ: the Context took each sample's values.
    assert np.abs(shared[0].signals["air_velocity"] - shared[1].signals["air_velocity"]).max() > 1.0
    # A latency is the diagram's own (its delay line): another one builds anew.
    latent = LoadScenario(
        scenario_name="realistic", data="sensing: {satellite: {latency_s: 0.3}}\n"
    )
    assert cache.structure(latent) != cache.structure(calm)


def test_the_settle_reference_reuses_one_control_diagram_for_any_wind():
    """A sweep's summary solves the hover in each sample's wind: one quadrotor
    control diagram per structure (its air's velocity a Context value), each
    equilibrium that of a diagram of its own."""
    from recovery_drake.analysis import operating_point
    from recovery_drake.systems.diagrams import MakeQuadrotorControlDiagram

    winds = ([3.0, -0.4, 0.0], [0.6, 2.2, 0.0])
    scenarios = [
        LoadScenario(
            scenario_name="realistic",
            data=f"air: {{mean_wind_m_per_s: {wind}, gusts: [], turbulence: {{intensity: none}}}}\n"
            f"carrier_manoeuvres: []\nrandom_seed: {seed}\n",
        )
        for seed, wind in enumerate(winds)
    ]
    keys = {operating_point._control_structure(s) for s in scenarios}
    assert len(keys) == 1
    positions = []
    for scenario in scenarios:
        reused = operating_point.find_quadrotor_equilibrium(scenario)
        diagram = MakeQuadrotorControlDiagram(scenario)
        alone = operating_point.solve_quadrotor_equilibrium(
            diagram, diagram.CreateDefaultContext(), scenario
        )
        np.testing.assert_array_equal(reused.state, alone.state)
        positions.append(reused.position)
    assert operating_point._CONTROL_DIAGRAMS.keys() >= keys
    # Each wind blows the hover its own way.
    assert np.abs(positions[0] - positions[1]).max() > 0.1
