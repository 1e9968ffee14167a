"""LQR origin of the gains, margins, delay margins and the gain sweep (gain_analysis)."""

import math

import numpy as np
import pytest
from pydrake.systems.controllers import LinearQuadraticRegulator

from recovery_drake.analysis import gain_analysis as ga
from recovery_drake.analysis import linearization as lin


@pytest.fixture(scope="module")
def models(paper_scenario):
    point = lin.find_quadrotor_equilibrium(paper_scenario)
    arm_point = lin.arm_equilibrium(paper_scenario, point.position)
    open_loop = lin.quadrotor_open_loop(paper_scenario, point)
    D = lin.cascade_controller_jacobian(paper_scenario, point)
    arm_open = lin.arm_open_loop(paper_scenario, arm_point)
    arm_D = lin.arm_controller_jacobian(paper_scenario, arm_point)
    return {
        "point": point,
        "arm_point": arm_point,
        "open_loop": open_loop,
        "D": D,
        "closed_loop": lin.quadrotor_closed_loop(paper_scenario, point),
        "arm_open": arm_open,
        "arm_D": arm_D,
        "design": ga.quadrotor_design_models(open_loop, D, paper_scenario.cascade_gains),
        "arm_design": ga.arm_design_models(paper_scenario, arm_open, arm_point),
        "loops": {
            loop.name: loop
            for loop in ga.quadrotor_broken_loops(open_loop, D)
            + ga.arm_broken_loops(arm_open, arm_D)
        },
    }


def _assert_same_eigenvalues(actual, expected, tolerance=1e-9):
    """One-to-one, in any order (equal eigenvalues of x and y sort either way)."""
    remaining = list(actual)
    assert len(remaining) == len(expected)
    for value in expected:
        distances = [abs(value - other) for other in remaining]
        k = int(np.argmin(distances))
        assert distances[k] <= tolerance * max(1.0, abs(value)), (value, remaining)
        remaining.pop(k)


# ---- loop models and LQR ----------------------------------------------------


def test_design_models_rebuild_the_closed_loop_blocks(models):
    """Each package model's A - B K is the closed loop's block of that loop (the
    inner loops exactly; the horizontal one with the attitude taken as instant)."""
    names = lin.QUADROTOR_STATE_NAMES
    closed = models["closed_loop"].A
    for gain_set, (model, *_) in models["design"].items():
        assert model.fit_residual < 1e-12, gain_set
        if gain_set == "K_xy":
            continue
        states = [names.index(s) for s in ga.QUADROTOR_LOOP_STATES[ga.GAIN_SET_LOOPS[gain_set]]]
        np.testing.assert_allclose(
            model.A - model.B @ model.K, closed[np.ix_(states, states)], atol=1e-12
        )
    horizontal = models["design"]["K_xy"][0]
    assert horizontal.B[1, 0] == pytest.approx(9.81)  # xddot = g u_xd at hover


def test_every_reported_lqr_weight_set_reproduces_its_gains(models, paper_scenario):
    checks = [ga.inverse_lqr(m) for ms in models["design"].values() for m in ms]
    checks += list(
        ga.arm_inverse_lqr(models["arm_design"], models["arm_point"], [6, 15, 6]).joints.values()
    )
    reported = [check for check in checks if check.exact]
    assert len(reported) >= 7
    for check in reported:
        model = check.model
        K, _ = LinearQuadraticRegulator(model.A, model.B, np.diag(check.Q), np.eye(1))
        assert np.all(check.Q >= 0)
        # To the paper's printed precision: half a unit in the 4th decimal.
        assert np.max(np.abs(K - model.K)) <= 0.5e-4 * (1 + 1e-9), (model.name, K, model.K)


def test_paper_gains_are_lqr_of_the_package_models(models):
    for gain_set, (model, *_alternatives) in models["design"].items():
        check = ga.inverse_lqr(model)
        assert check.exact, (gain_set, check.reason)
        # The double-integrator closed form: q1 = kp^2, q2 = kd^2 - 2 kp / b.
        (kp, kd), b = model.K[0], model.B[1, 0]
        np.testing.assert_allclose(check.Q_fit, [kp**2, kd**2 - 2 * kp / b], rtol=1e-9)


def test_attitude_gains_need_the_inertia(models):
    """With B = 1 instead of 1/I, roll and pitch would need a negative weight."""
    for gain_set in ("K_tau_roll", "K_tau_pitch", "K_xy"):
        unit = models["design"][gain_set][1]
        assert unit.B[1, 0] == 1.0
        check = ga.inverse_lqr(unit)
        assert not check.exact and check.Q is None
        assert check.Q_fit[1] < 0 and check.closed_loop_damping_ratio < 1 / math.sqrt(2)
        assert "q2" in check.reason


def test_arm_gains_are_not_lqr(models, paper_scenario):
    arm = ga.arm_inverse_lqr(models["arm_design"], models["arm_point"], paper_scenario.arm_gains.kd)
    assert not arm.exact and arm.coupled.inverse_residual > 1e-4
    M = models["arm_point"].mass_matrix
    assert arm.velocity_block_asymmetry == pytest.approx(
        abs(M[1, 2]) * abs(paper_scenario.arm_gains.kd[1] - paper_scenario.arm_gains.kd[2])
    )
    # Joint 1 is uncoupled (M12 = M13 = 0) and too lightly damped for any LQR.
    kp1, kd1 = paper_scenario.arm_gains.kp[0], paper_scenario.arm_gains.kd[0]
    joint1 = arm.joints["joint1"]
    assert not joint1.exact
    assert joint1.Q_fit[1] == pytest.approx(kd1**2 - 2 * kp1 * M[0, 0])
    assert "M(q*) Kd" in arm.reason
    # The arm's coupled model: A - B K is the arm's closed loop.
    coupled = models["arm_design"]["coupled"]
    closed = lin.arm_closed_loop(paper_scenario, models["arm_point"]).A
    np.testing.assert_allclose(coupled.A - coupled.B @ coupled.K, closed, atol=1e-9)


# ---- modes ------------------------------------------------------------------


def test_modes_are_grouped_by_loop(models):
    modes = ga.classify_modes(
        models["closed_loop"].A, lin.QUADROTOR_STATE_NAMES, ga.QUADROTOR_LOOP_STATES
    )
    assert len(modes) == 12
    _assert_same_eigenvalues([m.eigenvalue for m in modes], models["closed_loop"].eigenvalues())
    by_loop = {}
    for mode in modes:
        assert sum(mode.participation.values()) == pytest.approx(1.0)
        assert mode.participation[mode.loop] == max(mode.participation.values())
        by_loop.setdefault(mode.loop, []).append(mode)
        assert mode.time_constant_s == pytest.approx(-1 / mode.eigenvalue.real)
        assert 0 < mode.damping_ratio <= 1
    # Altitude and yaw are decoupled second-order loops; x and pitch share four modes.
    assert len(by_loop["altitude"]) == 2 and len(by_loop["yaw"]) == 2
    assert len(by_loop["x"]) + len(by_loop["pitch"]) == 4
    assert len(by_loop["y"]) + len(by_loop["roll"]) == 4


# ---- margins ----------------------------------------------------------------


def test_altitude_margins_match_the_closed_form(models, paper_scenario):
    """L(s) = (kd s + kp) / s^2: |L(jw)| = 1 at w^4 = kd^2 w^2 + kp^2."""
    kp, kd = paper_scenario.cascade_gains.K_z
    w_c = math.sqrt((kd**2 + math.sqrt(kd**4 + 4 * kp**2)) / 2)
    phase_margin = math.degrees(math.atan2(kd * w_c, kp))
    margins = ga.loop_margins(models["loops"]["altitude"])
    assert margins.crossover_rad_s == pytest.approx(w_c, rel=1e-9)
    assert margins.phase_margin_deg == pytest.approx(phase_margin, rel=1e-9)
    assert margins.delay_margin_s == pytest.approx(math.radians(phase_margin) / w_c, rel=1e-9)
    assert math.isinf(margins.gain_margin)


@pytest.mark.parametrize("name", list(ga.QUADROTOR_LOOP_STATES) + list(ga.ARM_LOOP_STATES))
def test_delay_margin_is_confirmed_by_simulation(models, name):
    loop = models["loops"][name]
    margins = ga.loop_margins(loop)
    assert margins.closed_loop_stable and 0 < margins.delay_margin_s < math.inf
    under, over = ga.confirm_delay_margin(loop, margins, fraction=0.03, periods=40)
    assert under.stable, under.growth_ratio
    assert not over.stable, over.growth_ratio


@pytest.mark.parametrize("name", ["x", "roll"])
def test_gain_margins_bound_the_loop_gain(models, name):
    loop = models["loops"][name]
    margins = ga.loop_margins(loop)
    for limit in (margins.gain_margin, margins.gain_margin_lower):
        if 0 < limit < math.inf:
            inside = limit * (0.98 if limit > 1 else 1.02)
            outside = limit * (1.02 if limit > 1 else 0.98)
            assert np.max(np.linalg.eigvals(loop.closed_loop_matrix(inside)).real) < 0
            assert np.max(np.linalg.eigvals(loop.closed_loop_matrix(outside)).real) > 0


# ---- sweep ------------------------------------------------------------------


@pytest.mark.parametrize(
    "gain_set, loop, side", [("K_xy", "x", "upper"), ("K_tau_roll", "roll", "lower")]
)
def test_sweep_limits_are_the_gain_margins(paper_scenario, models, gain_set, loop, side):
    """Rebuilding the controller with scaled gains loses stability where the broken
    loop's gain margin says (a wider range than the paper's 0.1-10, where both lie)."""
    sweep = ga.gain_sweep(paper_scenario, gain_set, np.logspace(-2, 2, 9))
    margins = ga.loop_margins(models["loops"][loop])
    expected = margins.gain_margin if side == "upper" else margins.gain_margin_lower
    found = sweep.upper_limit if side == "upper" else sweep.lower_limit
    assert found == pytest.approx(expected, rel=1e-6)
    assert sweep.stable_at_paper_gains


def test_paper_range_sweep(paper_scenario, models):
    scales = np.logspace(-1, 1, 5)
    sweep = ga.gain_sweep(paper_scenario, "K_arm", scales, arm_operating_point=models["arm_point"])
    assert sweep.eigenvalues.shape == (5, 6)
    # PD + gravity on a mechanical system: stable for any positive scale.
    assert sweep.lower_limit is None and sweep.upper_limit is None
    assert np.all(sweep.max_real_part < 0)
    quad = ga.gain_sweep(paper_scenario, "K_z", scales)
    _assert_same_eigenvalues(quad.eigenvalues[2], models["closed_loop"].eigenvalues())
    with pytest.raises(ValueError, match="gain_set"):
        ga.gain_sweep(paper_scenario, "K_nope", scales)
