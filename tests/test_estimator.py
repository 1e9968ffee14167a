"""The fast Kalman filter (systems/estimator.py) against the 9-state filter it
replaced (tests/oracles/kalman_reference.py), fed the same delayed,
out-of-order, sometimes invalid measurements."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from recovery_drake.model.estimation import axes_of, predict, state_of, update_position
from recovery_drake.systems.estimator import TranslationalEstimator
from tests.oracles.kalman_reference import ReferenceEstimator
from tests.oracles.kalman_reference import predict as predict_9
from tests.oracles.kalman_reference import update_position as update_9

CONSTANTS = [1.64, 0.044, 0.044, 0.088, 90e-6, 9.81]


def _arguments(history_s):
    x0 = np.zeros(12)
    x0[6:9] = (2.657, 2.0, 3.0)
    return dict(
        rate_hz=100.0,
        satellite_covariance=np.diag([0.02, 0.02, 0.03]) ** 2,
        vision_covariance=np.eye(3) * 0.005**2,
        acceleration_noise=0.5,
        bias_noise=0.05,
        initial_state=x0,
        initial_sigma=[1.0, 0.5, 0.2],
        quadrotor_constants=CONSTANTS,
        horizontal_sign=1.0,
        history_s=history_s,
    )


def _sample(t, period, latency):
    """The sample time a sensor of this period and latency delivers at t (or None)."""
    taken = np.floor((t - latency) / period + 1e-9) * period
    return taken if taken >= 0 else None


def _feed(simulator, system, t, rng_values):
    """Fixes the estimator's inputs at t from a scripted flight (same for both)."""
    context = simulator.get_mutable_context()
    system_context = system.GetMyMutableContextFromRoot(context)
    truth = lambda s: np.array([2.0 - 0.3 * s, 2.0 - 0.2 * s, 3.0 - 0.4 * s])  # noqa: E731
    satellite_time = _sample(t, 0.1, 0.2)
    vision_time = _sample(t, 1 / 30, 1 / 30)
    satellite = (
        [*(truth(satellite_time) + rng_values[0]), satellite_time, 1.0]
        if satellite_time is not None
        else [0.0] * 5
    )
    # The camera loses the quadrotor between 1 s and 1.5 s.
    vision_valid = vision_time is not None and not 1.0 <= vision_time < 1.5
    vision = (
        [*(truth(vision_time) + rng_values[1]), vision_time, 1.0 if vision_valid else 0.0]
        if vision_time is not None
        else [0.0] * 5
    )
    inertial = [*(0.05 * rng_values[2]), *(0.1 * rng_values[3]), t, 1.0 if t > 0.02 else 0.0]
    system.get_input_port_of("satellite").FixValue(system_context, satellite)
    system.get_input_port_of("vision").FixValue(system_context, vision)
    system.get_input_port_of("inertial").FixValue(system_context, inertial)
    system.get_thrust_and_torques_input_port().FixValue(
        system_context, [16.0 + rng_values[4][0], 0.0, 0.0, 0.0]
    )
    if t >= 1.7:  # the gripper's pull, measured at the wrist
        system.get_known_external_force_input_port().FixValue(system_context, [0.5, -0.2, 3.0])


@pytest.mark.parametrize("history_s", [0.35, 0.5])
def test_the_fast_filter_is_the_reference_filter_to_rounding(history_s):
    fast = TranslationalEstimator(**_arguments(history_s))
    reference = ReferenceEstimator(**_arguments(history_s))
    simulators = [Simulator(system) for system in (fast, reference)]
    for simulator, system in zip(simulators, (fast, reference), strict=True):
        context = simulator.get_mutable_context()
        system.set_initial_estimate(context, np.random.default_rng(7))
        _feed(simulator, system, 0.0, np.zeros((5, 3)))
        simulator.Initialize()
    rng = np.random.default_rng(3)
    largest = 0.0
    for k in range(1, 301):
        t = k * 0.01
        values = rng.standard_normal((5, 3)) * [[0.02], [0.005], [1.0], [1.0], [0.5]]
        outputs = []
        for simulator, system in zip(simulators, (fast, reference), strict=True):
            # Inputs change just before the filter's step at t.
            simulator.AdvanceTo(t - 1e-4)
            _feed(simulator, system, t, values)
            simulator.AdvanceTo(t)
            context = simulator.get_context()
            outputs.append(
                np.concatenate(
                    [
                        system.get_output_port(0).Eval(context),
                        system.get_output_port(1).Eval(context),
                    ]
                )
            )
        np.testing.assert_allclose(outputs[0], outputs[1], rtol=1e-12, atol=1e-13)
        largest = max(largest, np.abs(outputs[0] - outputs[1]).max())
    # The filter did move: it converged from its 1 m prior onto the scripted path.
    assert np.linalg.norm(outputs[0][6:9] - [2.0 - 0.9, 2.0 - 0.6, 3.0 - 1.2]) < 0.05
    assert outputs[0][18] < 0.05  # sigma_x shrank from 1 m


def test_the_axes_are_the_nine_state_to_rounding():
    """One predict and one update on the axes equal the 9-state's."""
    rng = np.random.default_rng(5)
    A = rng.standard_normal((9, 9))
    P9 = A @ A.T + np.eye(9)
    # Block diagonal by axis, as the filter's covariance always is.
    mask = np.kron(np.ones((3, 3)), np.eye(3))
    P9 = P9 * mask
    x9 = rng.standard_normal(9)
    a_u, z, r = rng.standard_normal(3), rng.standard_normal(3), np.array([0.1, 0.2, 0.3])
    X, P = axes_of(x9, P9)
    X, P = update_position(*predict(X, P, a_u, 0.03, 0.5, 0.05), z, r)
    x_ref, P_ref = update_9(*predict_9(x9, P9, a_u, 0.03, 0.5, 0.05), z, np.diag(r))
    x_axes, P_axes = state_of(X, P)
    np.testing.assert_allclose(x_axes, x_ref, rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(P_axes, P_ref, rtol=1e-12, atol=1e-14)


def test_a_covariance_that_couples_the_axes_is_refused():
    arguments = _arguments(0.5)
    arguments["vision_covariance"] = np.ones((3, 3))
    with pytest.raises(ValueError, match="vision_covariance must be a diagonal 3 x 3 matrix"):
        TranslationalEstimator(**arguments)


def test_the_history_is_fixed_size_numeric_state():
    estimator = TranslationalEstimator(**_arguments(0.5))
    context = estimator.CreateDefaultContext()
    assert context.num_abstract_states() == 0
    steps, measurements = estimator.history_capacity()
    assert steps == 53 and measurements == 2 * 54


def test_a_run_with_the_fast_filter_is_the_run_with_the_reference_filter(monkeypatch):
    """In the recovery diagram, through the entry (a latch on the estimate), the
    capture and the hold (the gripper's force known to the filter): the same
    run to rounding, the same event times."""
    import recovery_drake.systems.diagrams as diagrams
    from recovery_drake import LoadScenario, run_scenario

    scenario = LoadScenario(
        scenario_name="paper",
        data="sensing: {model: estimated}\ngrasp: {model: spring_damper}\n",
    )
    fast = run_scenario(scenario, 6.0)
    monkeypatch.setattr(diagrams, "TranslationalEstimator", ReferenceEstimator)
    reference = run_scenario(scenario, 6.0)
    assert fast.outcome == reference.outcome == "held"
    assert fast.scope_entry_time_s == reference.scope_entry_time_s
    assert fast.capture_time_s == pytest.approx(reference.capture_time_s, abs=1e-12)
    for key in ("quadrotor_state", "arm_state", "estimate"):
        np.testing.assert_allclose(fast.signals[key], reference.signals[key], atol=1e-9)
