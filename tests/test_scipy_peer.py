"""The bench's plain-math scipy peer integrates the package's closed loop."""

import numpy as np
import pytest

from benchmarks.scipy_peer import PlainClosedLoop
from recovery_drake import LoadScenario
from tests.oracles.scipy_reference import ClosedLoopModel, simulate

TIMES = np.arange(0.0, 15.0 + 1e-9, 0.01)


@pytest.mark.parametrize(
    "data",
    [
        None,  # the paper run
        "horizontal_model: rigid_body\nwind_force_N: [0.3, -0.2, 0.1]",
        "elbow_branch: negative\nquadrotor_initial_state: {position_m: [1.5, -1.0, 2.0]}",
    ],
)
def test_the_plain_peer_matches_the_package_functions(data):
    scenario = LoadScenario(scenario_name="paper", data=data)
    runs = [
        simulate(scenario, "DOP853", 1e-10, 1e-10, t_eval=TIMES, model_class=model)
        for model in (ClosedLoopModel, PlainClosedLoop)
    ]
    oracle, peer = runs
    assert np.abs(peer.trajectory - oracle.trajectory).max() < 1e-7
    assert peer.scope_entry_time_s == pytest.approx(oracle.scope_entry_time_s, abs=1e-9)
    assert peer.capture_time_s == pytest.approx(oracle.capture_time_s, abs=1e-9)


def test_the_plain_peer_refuses_what_it_does_not_model():
    scenario = LoadScenario(scenario_name="paper", data="joint_velocity_reference: jacobian")
    with pytest.raises(ValueError, match="zero only"):
        PlainClosedLoop(scenario)
