"""The paper's section 4 result, reproduced by the shipped scenario."""

import copy
import dataclasses
import math

import numpy as np

from recovery_drake.report.summary import settle_time
from recovery_drake.systems.simulation import run_scenario


def _distance_to_rally(run):
    return np.linalg.norm(run.quadrotor_state[:, 6:9] - run.scenario.rally_point_m, axis=1)


def _tip_error(run):
    return np.linalg.norm(run.tip_position - run.quadrotor_state[:, 6:9], axis=1)


def _at(run, time):
    return int(np.argmin(np.abs(run.times - time)))


def test_scope_entry_between_3_and_3_5_s(paper_summary):
    # Paper: "enters the manipulator's scope at about 3rd second".
    assert 3.0 <= paper_summary["scope_entry_time_s"] <= 3.5


def test_quadrotor_within_1_cm_of_rally_point_by_9_s(paper_run, paper_summary):
    # Paper: "the quadrotor settles at about 8th second".
    after = paper_run.times >= 9.0
    assert np.all(_distance_to_rally(paper_run)[after] < 0.01)
    assert paper_summary["quad_settle_time_s"] <= 9.0


def test_tip_reaches_the_centre_of_mass(paper_run, paper_summary):
    # Paper: "the tip of it finally reaches the CoM ... at about 10th second".
    error = _tip_error(paper_run)
    assert np.all(error[paper_run.times >= 10.0] < 0.01)
    assert error[_at(paper_run, 15.0)] < 0.001
    assert paper_summary["final_tip_error_m"] < 0.001


def test_entry_time_is_the_reach_crossing(paper_run):
    """The witness time agrees with the logged distance crossing the reach."""
    from recovery_drake.model.arm_kinematics import ArmKinematics

    kinematics = ArmKinematics()
    distance = np.linalg.norm(paper_run.quadrotor_state[:, 6:9] - kinematics.p_AS(), axis=1)
    crossing = np.flatnonzero(distance <= kinematics.reach)[0]
    t0, t1 = paper_run.times[crossing - 1], paper_run.times[crossing]
    assert t0 < paper_run.scope_entry_time_s <= t1


def test_arm_holds_until_entry_then_moves(paper_run):
    before = paper_run.times < paper_run.scope_entry_time_s
    assert np.max(np.abs(paper_run.arm_state[before, :3])) < 1e-9
    assert np.max(np.abs(paper_run.arm_state[_at(paper_run, 6.0), :3])) > 0.5


def test_capture_detected_during_the_run(paper_run):
    radius = paper_run.scenario.capture_radius_m
    error = _tip_error(paper_run)
    first_inside = np.flatnonzero(error < radius)[0]
    assert paper_run.times[first_inside - 1] < paper_run.capture_time_s
    assert paper_run.capture_time_s <= paper_run.times[first_inside] + 1e-9


def test_result_is_converged_in_the_integrator_accuracy(paper_run, paper_scenario):
    config = copy.copy(paper_scenario.simulator_config)
    config.accuracy = paper_scenario.simulator_config.accuracy / 10
    tight = dataclasses.replace(paper_scenario, simulator_config=config)
    tight_run = run_scenario(tight)
    np.testing.assert_array_equal(tight_run.times, paper_run.times)
    quad_difference = np.max(
        np.abs(tight_run.quadrotor_state[:, 6:9] - paper_run.quadrotor_state[:, 6:9])
    )
    tip_difference = np.max(np.abs(tight_run.tip_position - paper_run.tip_position))
    assert quad_difference < 1e-3
    assert tip_difference < 1e-3
    assert abs(tight_run.scope_entry_time_s - paper_run.scope_entry_time_s) < 1e-3


def test_rigid_body_model_also_converges(paper_run, paper_scenario):
    """The physically consistent model (with the matching controller sign)."""
    rigid = run_scenario(dataclasses.replace(paper_scenario, horizontal_model="rigid_body"))
    assert _distance_to_rally(rigid)[-1] < 0.001
    assert _tip_error(rigid)[-1] < 0.001
    # The two models differ: the initial tilt pushes the printed model and
    # the rigid body in opposite horizontal directions.
    difference = np.max(
        np.linalg.norm(rigid.quadrotor_state[:, 6:9] - paper_run.quadrotor_state[:, 6:9], axis=1)
    )
    assert difference > 0.05
    print(f"max position difference printed vs rigid body: {difference:.3f} m")
    assert math.isfinite(rigid.scope_entry_time_s)


def test_settle_time_definition():
    times = np.arange(6) * 1.0
    assert settle_time(times, np.array([5, 4, 0.5, 2, 0.1, 0.1]), 1.0) == 4.0
    assert settle_time(times, np.array([0, 0, 0, 0, 0, 0.0]), 1.0) == 0.0
    assert math.isnan(settle_time(times, np.array([0, 0, 0, 0, 0, 2.0]), 1.0))


def test_upright_mount_also_catches(paper_scenario):
    """An upright arm (link 1 up, X_NA = Rx(180 deg) at 1 m below the carrier)
    with its shoulder where the hanging arm's is: the same rally point."""
    from pydrake.common.schema import Rotation, Transform

    mount = Transform()
    mount.translation = [0.0, 0.0, 1.0]
    mount.rotation = Rotation()
    mount.rotation.set_rpy_deg([180.0, 0.0, 0.0])
    upright = dataclasses.replace(paper_scenario, arm_mount=mount)
    run = run_scenario(upright)
    assert 3.0 <= run.scope_entry_time_s <= 3.5
    assert _tip_error(run)[-1] < 0.001
    # The arm started straight out along x_A; link 1 now points up (-z_N).
    np.testing.assert_allclose(run.tip_position[0], [1.0, 0.0, 0.5], atol=1e-12)
