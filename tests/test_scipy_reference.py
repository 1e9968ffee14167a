"""The independent scipy model of benchmarks/ reproduces the Drake paper run."""

import numpy as np
import pytest

from recovery_drake.scenario import LoadScenario
from recovery_drake.systems.simulation import run_scenario
from tests.oracles import arm_closed_form, scipy_reference

STATE_TOLERANCE = 1e-3
EVENT_TIME_TOLERANCE_S = 1e-3


@pytest.fixture(scope="module")
def scenario():
    return LoadScenario(scenario_name="paper")


@pytest.fixture(scope="module")
def drake_run(scenario):
    return run_scenario(scenario)


@pytest.fixture(scope="module")
def reference(scenario, drake_run):
    return scipy_reference.simulate(scenario, "LSODA", t_eval=drake_run.times)


def test_reference_reaches_the_end(scenario, reference):
    assert reference.t_final == scenario.duration_s
    assert reference.state.shape == (scipy_reference.STATE_SIZE,)
    assert np.all(np.isfinite(reference.state))


def test_final_state_matches_drake(drake_run, reference):
    assert drake_run.times[-1] == pytest.approx(reference.t_final, abs=1e-12)
    np.testing.assert_allclose(
        reference.quadrotor_position, drake_run.quadrotor_state[-1, 6:9], atol=STATE_TOLERANCE
    )
    np.testing.assert_allclose(
        reference.arm_positions, drake_run.arm_state[-1, :3], atol=STATE_TOLERANCE
    )
    drake_state = np.concatenate([drake_run.quadrotor_state[-1], drake_run.arm_state[-1]])
    np.testing.assert_allclose(reference.state, drake_state, atol=STATE_TOLERANCE)


def test_trajectory_and_events_match_drake(drake_run, reference):
    np.testing.assert_array_equal(reference.times, drake_run.times)
    drake = np.hstack([drake_run.quadrotor_state, drake_run.arm_state])
    np.testing.assert_allclose(reference.trajectory, drake, atol=STATE_TOLERANCE)
    # The arm really moved, so the comparison covers the engaged phase.
    assert np.abs(drake_run.arm_state[:, :3]).max() > 0.5
    assert reference.scope_entry_time_s == pytest.approx(
        drake_run.scope_entry_time_s, abs=EVENT_TIME_TOLERANCE_S
    )
    assert reference.capture_time_s == pytest.approx(
        drake_run.capture_time_s, abs=EVENT_TIME_TOLERANCE_S
    )


def test_reference_holds_the_arm_until_the_scope_entry(reference):
    before = reference.times < reference.scope_entry_time_s
    assert before.sum() > 100  # the entry is seconds into the run
    np.testing.assert_array_equal(reference.trajectory[before, 12:18], 0.0)
    assert np.abs(reference.trajectory[~before, 12:15]).max() > 0.5


def test_urdf_effort_limits_are_read():
    np.testing.assert_array_equal(scipy_reference.urdf_effort_limits(), [150.0, 150.0, 150.0])


def test_reference_torque_saturates(scenario):
    model = scipy_reference.ClosedLoopModel(scenario)
    y = model.initial_state()
    y[15:18] = [100.0, -100.0, 100.0]  # Kd w is 600 N m and more
    np.testing.assert_array_equal(model.joint_torque(y, engaged=False), [-150.0, 150.0, -150.0])
    y[15:18] = [1.0, -1.0, 1.0]  # within the limits: eq (11) unclipped
    expected = -model.kd * y[15:18] + arm_closed_form.gravity_vector(
        y[12:15], model.params, model.gravity_sign
    )
    np.testing.assert_allclose(model.joint_torque(y, engaged=False), expected, rtol=1e-15)
    assert np.abs(expected).max() < 150.0
