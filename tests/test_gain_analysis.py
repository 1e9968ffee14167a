"""Modes, LQR origin of the gains, margins (python-control), delay margins and the gain
sweep (analysis/modes.py, design_models.py, inverse_lqr.py, broken_loops.py, margins.py,
delay.py, gain_sweep.py)."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.systems.controllers import LinearQuadraticRegulator

from recovery_drake.analysis import gain_sweep as gain_sweep_module
from recovery_drake.analysis import linear_models
from recovery_drake.analysis.analyze import analyze
from recovery_drake.analysis.broken_loops import arm_broken_loops, quadrotor_broken_loops
from recovery_drake.analysis.delay import confirm_delay_margin
from recovery_drake.analysis.design_models import arm_design_models, quadrotor_design_models
from recovery_drake.analysis.gain_sweep import gain_sweep
from recovery_drake.analysis.inverse_lqr import arm_inverse_lqr, inverse_lqr
from recovery_drake.analysis.loops import (
    ARM_LOOP_STATES,
    GAIN_SET_LOOPS,
    QUADROTOR_LOOP_STATES,
    QUADROTOR_STATE_NAMES,
)
from recovery_drake.analysis.margins import loop_margins, undamped_poles
from recovery_drake.analysis.modes import classify_modes
from recovery_drake.analysis.operating_point import arm_equilibrium, find_quadrotor_equilibrium
from recovery_drake.report.analysis_figures import figure_margins


@pytest.fixture(scope="module")
def models(paper_scenario):
    point = find_quadrotor_equilibrium(paper_scenario)
    arm_point = arm_equilibrium(paper_scenario, point.position)
    open_loop = linear_models.quadrotor_open_loop(paper_scenario, point)
    D = linear_models.cascade_controller_jacobian(paper_scenario, point)
    arm_open = linear_models.arm_open_loop(paper_scenario, arm_point)
    arm_D = linear_models.arm_controller_jacobian(paper_scenario, arm_point)
    return {
        "point": point,
        "arm_point": arm_point,
        "open_loop": open_loop,
        "D": D,
        "closed_loop": linear_models.quadrotor_closed_loop(paper_scenario, point),
        "arm_open": arm_open,
        "arm_D": arm_D,
        "design": quadrotor_design_models(open_loop, D, paper_scenario.cascade_gains),
        "arm_design": arm_design_models(paper_scenario, arm_open, arm_point),
        "loops": {
            loop.name: loop
            for loop in quadrotor_broken_loops(open_loop, D) + arm_broken_loops(arm_open, arm_D)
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
    names = QUADROTOR_STATE_NAMES
    closed = models["closed_loop"].A
    for gain_set, (model, *_) in models["design"].items():
        assert model.fit_residual < 1e-12, gain_set
        if gain_set == "K_xy":
            continue
        states = [names.index(s) for s in QUADROTOR_LOOP_STATES[GAIN_SET_LOOPS[gain_set]]]
        np.testing.assert_allclose(
            model.A - model.B @ model.K, closed[np.ix_(states, states)], atol=1e-12
        )
    horizontal = models["design"]["K_xy"][0]
    assert horizontal.B[1, 0] == pytest.approx(9.81)  # xddot = g u_xd at hover


def test_every_reported_lqr_weight_set_reproduces_its_gains(models, paper_scenario):
    checks = [inverse_lqr(m) for ms in models["design"].values() for m in ms]
    checks += list(
        arm_inverse_lqr(models["arm_design"], models["arm_point"], [6, 15, 6]).joints.values()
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
        check = inverse_lqr(model)
        assert check.exact, (gain_set, check.reason)
        # The double-integrator closed form: q1 = kp^2, q2 = kd^2 - 2 kp / b.
        (kp, kd), b = model.K[0], model.B[1, 0]
        np.testing.assert_allclose(check.Q_fit, [kp**2, kd**2 - 2 * kp / b], rtol=1e-9)


def test_attitude_gains_need_the_inertia(models):
    """With B = 1 instead of 1/I, roll and pitch would need a negative weight."""
    for gain_set in ("K_tau_roll", "K_tau_pitch", "K_xy"):
        unit = models["design"][gain_set][1]
        assert unit.B[1, 0] == 1.0
        check = inverse_lqr(unit)
        assert not check.exact and check.Q is None
        assert check.Q_fit[1] < 0 and check.closed_loop_damping_ratio < 1 / math.sqrt(2)
        assert "q2" in check.reason


def test_arm_gains_are_not_lqr(models, paper_scenario):
    arm = arm_inverse_lqr(models["arm_design"], models["arm_point"], paper_scenario.arm_gains.kd)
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
    closed = linear_models.arm_closed_loop(paper_scenario, models["arm_point"]).A
    np.testing.assert_allclose(coupled.A - coupled.B @ coupled.K, closed, atol=1e-9)


# ---- modes ------------------------------------------------------------------


def test_modes_are_grouped_by_loop(models):
    modes = classify_modes(models["closed_loop"].A, QUADROTOR_STATE_NAMES, QUADROTOR_LOOP_STATES)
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
    margins = loop_margins(models["loops"]["altitude"])
    assert margins.crossover_rad_s == pytest.approx(w_c, rel=1e-9)
    assert margins.phase_margin_deg == pytest.approx(phase_margin, rel=1e-9)
    assert margins.delay_margin_s == pytest.approx(math.radians(phase_margin) / w_c, rel=1e-9)
    assert math.isinf(margins.gain_margin)


@pytest.mark.parametrize("name", list(QUADROTOR_LOOP_STATES) + list(ARM_LOOP_STATES))
def test_delay_margin_is_confirmed_by_simulation(models, name):
    loop = models["loops"][name]
    margins = loop_margins(loop)
    assert margins.closed_loop_stable and 0 < margins.delay_margin_s < math.inf
    under, over = confirm_delay_margin(loop, margins, fraction=0.03, periods=40)
    assert under.stable, under.growth_ratio
    assert not over.stable, over.growth_ratio


def test_margin_figures(models):
    """The figures the README quotes, to their printed digits."""
    margins = {name: loop_margins(loop) for name, loop in models["loops"].items()}
    assert margins["altitude"].phase_margin_deg == pytest.approx(79.2, abs=0.05)
    assert margins["altitude"].delay_margin_s == pytest.approx(0.336, abs=5e-4)
    for name in ("x", "y"):
        assert margins[name].phase_margin_deg == pytest.approx(30.2, abs=0.05)
        assert margins[name].gain_margin == pytest.approx(19.7, abs=0.05)
    for name in ("roll", "pitch"):
        assert margins[name].gain_margin_lower == pytest.approx(0.051, abs=5e-4)
        assert margins[name].delay_margin_s == pytest.approx(0.0148, abs=5e-5)
    for name, phase_margin in zip(ARM_LOOP_STATES, (61.2, 76.6, 89.7), strict=True):
        assert margins[name].phase_margin_deg == pytest.approx(phase_margin, abs=0.05)


@pytest.mark.parametrize("name", list(QUADROTOR_LOOP_STATES) + list(ARM_LOOP_STATES))
def test_margins_agree_with_the_frequency_response(models, name):
    """python-control's crossings, checked on L(jw) evaluated independently (a linear
    solve of (jwI - A) x = b per frequency): |L| = 1 at the gain crossovers, the phase
    margin is 180 deg + angle L there, L is real and negative at the phase crossovers."""
    loop = models["loops"][name]
    margins = loop_margins(loop)
    assert margins.gain_crossovers_rad_s  # every loop crosses 0 dB once
    for frequency in margins.gain_crossovers_rad_s:
        value = loop.frequency_response([frequency])[0]
        assert abs(value) == pytest.approx(1.0, rel=1e-9)
    value = loop.frequency_response([margins.crossover_rad_s])[0]
    assert margins.phase_margin_deg == pytest.approx(math.degrees(np.angle(-value)), abs=1e-7)
    critical = []
    for frequency in margins.phase_crossovers_rad_s:
        value = loop.frequency_response([frequency])[0]
        assert value.real < 0 and abs(value.imag) <= 1e-9 * abs(value)
        critical.append(1 / abs(value))
    upper = min([k for k in critical if k > 1], default=math.inf)
    lower = max([k for k in critical if k < 1], default=0.0)
    assert margins.gain_margin == pytest.approx(upper, rel=1e-9)
    assert margins.gain_margin_lower == pytest.approx(lower, rel=1e-9)


# Which loops have a finite gain margin, and on which side (all others: 0 and inf).
FINITE_GAIN_MARGINS = {
    "x": "upper",
    "y": "upper",
    "roll": "lower",
    "pitch": "lower",
    "joint2": "lower",
}


@pytest.mark.parametrize("name", list(QUADROTOR_LOOP_STATES) + list(ARM_LOOP_STATES))
def test_gain_margins_bound_the_loop_gain(models, name):
    """Independent of python-control: the closed loop with the loop gain at 0.97 and
    1.03 times each finite gain margin is stable inside it and unstable outside."""
    loop = models["loops"][name]
    margins = loop_margins(loop)
    finite = {
        side: limit
        for side, limit in (("upper", margins.gain_margin), ("lower", margins.gain_margin_lower))
        if 0 < limit < math.inf
    }
    assert set(finite) == ({FINITE_GAIN_MARGINS[name]} if name in FINITE_GAIN_MARGINS else set())
    assert np.max(np.linalg.eigvals(loop.closed_loop_matrix(1.0)).real) < 0
    for side, limit in finite.items():
        inside, outside = (0.97, 1.03) if side == "upper" else (1.03, 0.97)
        assert np.max(np.linalg.eigvals(loop.closed_loop_matrix(inside * limit)).real) < 0
        assert np.max(np.linalg.eigvals(loop.closed_loop_matrix(outside * limit)).real) > 0


def test_joint2_lower_gain_margin_is_at_zero_frequency(models):
    """Cut at its torque, joint 2 loses its gravity compensation: the cut arm has an
    unstable pole, and L(0) is real and negative, so the loop gain may not shrink below
    1 / |L(0)|; python-control finds that crossing at w = 0."""
    loop = models["loops"]["joint2"]
    margins = loop_margins(loop)
    assert np.max(np.linalg.eigvals(loop.A).real) > 0
    dc_gain = loop.c @ np.linalg.solve(-loop.A, loop.b)
    assert dc_gain < -1
    assert margins.phase_crossovers_rad_s == [0.0]
    assert margins.gain_margin_lower == pytest.approx(1 / abs(dc_gain), rel=1e-9)


def test_joint3_spike_is_an_undamped_pole_of_the_cut_loop(models, paper_scenario):
    """Cut at joint 3, link 3 swings freely: at q3 = 90 deg M23 = M33, so joint 3's
    equation closes on q2 + q3 with the gravity stiffness g3 and no damping, a pole
    pair at +-j sqrt(g3 / M33) that no zero of L cancels.  The margin figure says so."""
    M = models["arm_point"].mass_matrix
    assert models["arm_point"].positions[2] == pytest.approx(math.pi / 2)
    assert M[1, 2] == pytest.approx(M[2, 2], rel=1e-12)
    D = models["arm_D"]
    gravity_stiffness = D[2, 1]  # d tau_g3 / d q2 = d tau_g3 / d q3 (q2 + q3 only)
    assert D[2, 2] + paper_scenario.arm_gains.kp[2] == pytest.approx(gravity_stiffness)
    found = {name: undamped_poles(loop) for name, loop in models["loops"].items()}
    assert [name for name, poles in found.items() if poles] == ["joint3"]
    ((pole, zeros),) = found["joint3"]
    assert abs(pole.real) < 1e-12
    assert pole.imag == pytest.approx(math.sqrt(gravity_stiffness / M[2, 2]), rel=1e-9)
    assert pole.imag == pytest.approx(4.556, abs=5e-4)
    assert np.min(np.abs(zeros - pole)) > 1.0 and np.all(zeros.real < 0)
    analysis = analyze(paper_scenario, sweep_scales=[1.0])
    texts = [text.get_text() for ax in figure_margins(analysis).axes for text in ax.texts]
    assert any("joint3: undamped pole pair ±4.556j" in text for text in texts), texts


# ---- sweep ------------------------------------------------------------------


@pytest.mark.parametrize(
    "gain_set, loop, side", [("K_xy", "x", "upper"), ("K_tau_roll", "roll", "lower")]
)
def test_sweep_limits_are_the_gain_margins(paper_scenario, models, gain_set, loop, side):
    """Rebuilding the controller with scaled gains loses stability where the broken
    loop's gain margin says (a wider range than the paper's 0.1-10, where both lie)."""
    sweep = gain_sweep(paper_scenario, gain_set, np.logspace(-2, 2, 9))
    margins = loop_margins(models["loops"][loop])
    expected = margins.gain_margin if side == "upper" else margins.gain_margin_lower
    found = sweep.upper_limit if side == "upper" else sweep.lower_limit
    assert found == pytest.approx(expected, rel=1e-6)
    assert sweep.stable_at_paper_gains


@pytest.mark.parametrize("gain_set", ["K_z", "K_xy", "K_tau_roll"])
def test_cascade_sweep_sets_the_gains_in_one_context(paper_scenario, monkeypatch, gain_set):
    """The cascade sweep builds one diagram and changes the gains in its Context; its
    eigenvalues are those of a diagram rebuilt with the scaled gains, at two scales,
    under a wind whose offset hover moves with the gains."""
    windy = dataclasses.replace(paper_scenario, wind_force_N=[0.3, -0.2, 0.5])
    built = []
    make = gain_sweep_module.MakeQuadrotorControlDiagram

    def counting(scenario):
        built.append(scenario)
        return make(scenario)

    monkeypatch.setattr(gain_sweep_module, "MakeQuadrotorControlDiagram", counting)
    scales = [0.5, 2.0]
    sweep = gain_sweep(windy, gain_set, scales)
    assert len(built) == 1
    paper_gains = getattr(windy.cascade_gains, gain_set)
    hovers = []
    for scale, eigenvalues in zip(scales, sweep.eigenvalues, strict=True):
        gains = dataclasses.replace(
            windy.cascade_gains, **{gain_set: [scale * k for k in paper_gains]}
        )
        rebuilt = dataclasses.replace(windy, cascade_gains=gains)
        point = find_quadrotor_equilibrium(rebuilt)
        hovers.append(point.state)
        expected = linear_models.quadrotor_closed_loop(rebuilt, point).eigenvalues()
        _assert_same_eigenvalues(eigenvalues, expected)
    assert not np.allclose(sweep.eigenvalues[0], sweep.eigenvalues[1])
    if gain_set != "K_tau_roll":  # a position gain set moves the offset hover
        assert np.linalg.norm(hovers[0] - hovers[1]) > 1e-3


def test_paper_range_sweep(paper_scenario, models):
    scales = np.logspace(-1, 1, 5)
    sweep = gain_sweep(paper_scenario, "K_arm", scales, arm_operating_point=models["arm_point"])
    assert sweep.eigenvalues.shape == (5, 6)
    # PD + gravity on a mechanical system: stable for any positive scale.
    assert sweep.lower_limit is None and sweep.upper_limit is None
    assert np.all(sweep.max_real_part < 0)
    quad = gain_sweep(paper_scenario, "K_z", scales)
    _assert_same_eigenvalues(quad.eigenvalues[2], models["closed_loop"].eigenvalues())
    with pytest.raises(ValueError, match="gain_set"):
        gain_sweep(paper_scenario, "K_nope", scales)


@pytest.mark.parametrize("scales", [[], [-1.0], [float("nan")], [0.0]])
def test_gain_sweep_refuses_scales_that_are_not_finite_positive(paper_scenario, scales):
    from recovery_drake.analysis.gain_sweep import gain_sweep

    with pytest.raises(ValueError, match="scales must be finite positive numbers"):
        gain_sweep(paper_scenario, "K_z", scales)


def test_gain_sweep_of_the_arm_finds_its_operating_point(paper_scenario):
    from recovery_drake.analysis.gain_sweep import gain_sweep

    sweep = gain_sweep(paper_scenario, "K_arm", [0.5, 1.0, 2.0])
    assert np.all(sweep.max_real_part < 0)  # the arm loop is stable at all three
    assert sweep.max_real_part[0] > sweep.max_real_part[2]  # stiffer gains, faster poles
