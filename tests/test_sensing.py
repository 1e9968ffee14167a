"""Sensors and the translational Kalman filter: tags, latencies, noise, consistency."""

import numpy as np
import pytest
from pydrake.common import RandomDistribution
from pydrake.symbolic import Expression, Variable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (
    ConstantVectorSource,
    LinearSystem,
    LogVectorOutput,
    RandomSource,
    SymbolicVectorSystem,
)

from recovery_drake.model.frames import GRAVITY_M_PER_S2
from recovery_drake.scenario import LoadScenario, ScenarioError
from recovery_drake.systems.diagrams import MakeRecoveryDiagram, SetInitialConditions
from recovery_drake.systems.estimator import TranslationalEstimator
from recovery_drake.systems.names import ESTIMATOR, SATELLITE_SENSOR
from recovery_drake.systems.quadrotor import quadrotor_constant_vector
from recovery_drake.systems.randomness import drake_generator
from recovery_drake.systems.sensors import AddSensors, satellite_sigmas
from recovery_drake.systems.simulation import run_scenario

ESTIMATED = "sensing: {model: estimated}\n"
SHOULDER = np.array([0.0, 0.0, 0.5])


def _ramp_state(builder):
    """A 12-state whose position is (t, 2t, 3t) + (0, 0, 0.5): it leaves the shoulder."""
    t = Variable("t")
    outputs = [Expression(0.0)] * 12
    outputs[6], outputs[7], outputs[8] = Expression(t), 2 * Expression(t), 3 * Expression(t) + 0.5
    outputs[9], outputs[10], outputs[11] = Expression(1.0), Expression(2.0), Expression(3.0)
    return builder.AddSystem(
        SymbolicVectorSystem(time=t, dynamics=[Expression(0.0)], output=outputs)
    ).get_output_port()


def _seed(diagram, context, seed):
    for index, name in enumerate(
        ("satellite_sensor_noise", "vision_sensor_noise", "inertial_sensor_noise")
    ):
        noise = diagram.GetSubsystemByName(name)
        noise.SetRandomContext(
            diagram.GetMutableSubsystemContext(noise, context), drake_generator(seed, 10 + index)
        )


def _sensor_log(scenario, duration, seed=0):
    builder = DiagramBuilder()
    ports = AddSensors(builder, scenario, _ramp_state(builder), SHOULDER)
    logs = {
        name: LogVectorOutput(port, builder, publish_period=1e-3) for name, port in ports.items()
    }
    diagram = builder.Build()
    simulator = Simulator(diagram)
    _seed(diagram, simulator.get_mutable_context(), seed)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    return {
        name: (log.FindLog(context).sample_times(), log.FindLog(context).data())
        for name, log in logs.items()
    }


def _samples(times, data):
    """The distinct samples a sensor delivered: (arrival time, value, tag), valid only."""
    valid = data[-1] == 1.0
    tags, first = np.unique(data[-2][valid], return_index=True)
    arrival = times[valid][first]
    return arrival, data[:-2, valid][:, first], tags


def test_a_sample_is_the_true_value_at_its_tag_plus_noise_delivered_after_the_latency():
    scenario = LoadScenario(scenario_name="paper", data=ESTIMATED)
    logs = _sensor_log(scenario, 60.0)
    arrival, values, tags = _samples(*logs["satellite"])
    satellite = scenario.sensing.satellite
    # Tagged at the sensor's sample instants, delivered one latency later
    # (to the logger's 1 ms), one every period.
    np.testing.assert_allclose(
        tags, np.round(tags * satellite.rate_hz) / satellite.rate_hz, atol=1e-9
    )
    np.testing.assert_allclose(arrival - tags, satellite.latency_s, atol=1.5e-3)
    assert len(tags) == pytest.approx(
        60.0 * satellite.rate_hz - satellite.latency_s * satellite.rate_hz, abs=2
    )
    truth = np.vstack([tags, 2 * tags, 3 * tags + 0.5])
    errors = values - truth
    # 590 samples: the standard deviation is within 10 % (about 3.5 sigma).
    np.testing.assert_allclose(errors.std(axis=1), satellite_sigmas(scenario), rtol=0.1)
    assert np.abs(errors.mean(axis=1)).max() < 0.1


def test_the_camera_sees_the_quadrotor_only_within_range_of_the_shoulder():
    scenario = LoadScenario(scenario_name="paper", data=ESTIMATED)
    times, data = _sensor_log(scenario, 2.0)["vision"]
    tags = data[3]
    distance = np.linalg.norm(np.vstack([tags, 2 * tags, 3 * tags]), axis=0)
    seen = data[4] == 1.0
    assert seen.any() and not seen.all()
    assert np.all(distance[seen] <= scenario.sensing.vision.range_m + 1e-9)
    # After the quadrotor left the range (at |(1, 2, 3)| t = 1.5 m), nothing comes.
    assert np.all(~seen[times > 1.5 / np.linalg.norm([1, 2, 3]) + 0.1])


def test_the_same_seed_gives_the_same_measurements():
    scenario = LoadScenario(scenario_name="paper", data=ESTIMATED)
    first = _sensor_log(scenario, 3.0, seed=4)["satellite"][1]
    np.testing.assert_array_equal(first, _sensor_log(scenario, 3.0, seed=4)["satellite"][1])
    assert np.abs(first - _sensor_log(scenario, 3.0, seed=5)["satellite"][1]).max() > 0.01


def _synthetic_run(scenario, duration, seed):
    """The filter on a truth drawn from its own model: white acceleration of
    density q_a and a random-walk bias of density q_b, level and hovering
    (so the thrust's acceleration a_u is zero)."""
    estimator = scenario.sensing.estimator
    q_a, q_b = estimator.acceleration_noise, estimator.bias_noise
    h = 0.002
    builder = DiagramBuilder()
    zero, eye = np.zeros((3, 3)), np.eye(3)
    A = np.block([[zero, eye, zero], [zero, zero, eye], [zero, zero, zero]])
    B = np.block([[zero, zero], [eye * np.sqrt(q_a / h), zero], [zero, eye * np.sqrt(q_b / h)]])
    C = np.zeros((12, 9))
    C[6:9, 0:3] = eye
    C[9:12, 3:6] = eye
    truth = builder.AddNamedSystem("truth", LinearSystem(A, B, C, np.zeros((12, 6))))
    noise = builder.AddNamedSystem("truth_noise", RandomSource(RandomDistribution.kGaussian, 6, h))
    builder.Connect(noise.get_output_port(), truth.get_input_port())
    sensors = AddSensors(builder, scenario, truth.get_output_port(), SHOULDER)
    filt = builder.AddNamedSystem(
        ESTIMATOR,
        TranslationalEstimator(
            rate_hz=estimator.rate_hz,
            satellite_covariance=np.diag(satellite_sigmas(scenario) ** 2),
            vision_covariance=np.eye(3) * scenario.sensing.vision.sigma_m**2,
            acceleration_noise=q_a,
            bias_noise=q_b,
            initial_state=np.zeros(12),
            initial_sigma=estimator.initial_sigma,
            quadrotor_constants=quadrotor_constant_vector(scenario.quadrotor),
            horizontal_sign=1.0,
            history_s=0.3,
        ),
    )
    for name, port in sensors.items():
        builder.Connect(port, filt.get_input_port_of(name))
    hover = builder.AddSystem(
        ConstantVectorSource([scenario.quadrotor.mass_kg * GRAVITY_M_PER_S2, 0.0, 0.0, 0.0])
    )
    builder.Connect(hover.get_output_port(), filt.get_thrust_and_torques_input_port())
    # The filter's output at a publish instant is its estimate of its last
    # step, one step earlier (a step at the same instant comes after the
    # publish): the truth is logged every step and taken one step back.
    step = 1.0 / estimator.rate_hz
    period = 25 * step
    estimate = LogVectorOutput(filt.get_estimate_output_port(), builder, publish_period=period)
    true = LogVectorOutput(truth.get_output_port(), builder, publish_period=step)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    _seed(diagram, context, seed)
    noise.SetRandomContext(
        diagram.GetMutableSubsystemContext(noise, context), drake_generator(seed, 20)
    )
    rng = np.random.default_rng(seed)
    # The truth starts at a draw of the filter's prior about its initial estimate.
    sigma_p, sigma_v, sigma_b = estimator.initial_sigma
    x0 = rng.standard_normal(9) * np.repeat([sigma_p, sigma_v, sigma_b], 3)
    diagram.GetMutableSubsystemContext(truth, context).SetContinuousState(x0)
    simulator.AdvanceTo(duration)
    e = estimate.FindLog(context).data().T
    truth_steps = true.FindLog(context).data().T
    # At t = 0 the estimate is the initial one; at 25 k steps, that of step 25 k - 1.
    x = np.vstack([truth_steps[:1], truth_steps[24::25][: len(e) - 1]])
    errors = np.hstack([e[:, 0:6] - x[:, 6:12]])
    return errors / e[:, 9:15]


def test_the_filter_is_consistent_on_a_truth_drawn_from_its_model():
    """NEES (Bar-Shalom et al. 2001, section 5.4): on a truth that follows the
    filter's own model, with both sensors' latencies and the camera's samples
    arriving before older satellite ones, each error of p and v normalised by
    its own sigma (the filter outputs the diagonal) has unit variance, and
    their six squares sum to 6 on average.  Averaged over 4 runs at each of 60
    instants that sum is about chi^2(24) / 4 (about: the components are
    correlated): 85 % of the instants must lie in its 95 % range [3.10, 9.91],
    and the mean over all 240 within 20 % of 6.  This catches the filter
    ignoring the latencies, re-running nothing, applying a measurement twice
    and an R too small; the covariance tests below catch a mis-scaled R or Q."""
    scenario = LoadScenario(
        scenario_name="paper",
        data="sensing: {model: estimated, vision: {range_m: 100.0}, inertial: "
        "{sigma_attitude_rad: 0.0, sigma_rate_rad_per_s: 0.0}, estimator: {rate_hz: 50.0}}\n",
    )
    runs = np.array([_synthetic_run(scenario, 30.0, seed) for seed in range(4)])
    nees = (runs[:, 1:, :] ** 2).sum(axis=2)  # (runs, instants): each chi^2(6)
    per_instant = nees.mean(axis=0)
    inside = (per_instant >= 3.10) & (per_instant <= 9.91)
    assert inside.mean() >= 0.85, per_instant
    assert nees.mean() == pytest.approx(6.0, rel=0.2)


def test_the_paper_run_on_estimates_is_caught_and_hands_over_to_vision():
    scenario = LoadScenario(scenario_name="paper", data=ESTIMATED)
    result = run_scenario(scenario, 8.0)
    assert result.outcome == "captured"
    estimate = result.signals["estimate"]
    truth = result.quadrotor_state
    distance = np.linalg.norm(truth[:, 6:9] - SHOULDER, axis=1)
    in_range = np.flatnonzero(distance <= scenario.sensing.vision.range_m)
    handover = result.times[in_range[0]]
    sigma = estimate[:, 9:12].max(axis=1)
    before = sigma[result.times < handover].min()
    # Satellite only: about its 0.3 m; within 0.3 s of the hand-over, vision's.
    assert 0.1 < before < 0.5
    after = sigma[result.times > handover + 0.3]
    assert after.max() < 0.02
    # No jump: the first vision-dominated estimate is within 3 sigma of the
    # satellite-only one it replaces.
    error = np.linalg.norm(estimate[:, 0:3] - truth[:, 6:9], axis=1)
    assert error[result.times > handover + 0.3].max() < 0.03
    k = in_range[0]
    jump = np.linalg.norm(estimate[k + 30, 0:3] - estimate[k - 1, 0:3])
    assert jump < 3 * np.sqrt(3) * before


def test_the_logged_measurements_are_the_sensors_samples(paper_scenario):
    scenario = LoadScenario(scenario_name="paper", data=ESTIMATED)
    result = run_scenario(scenario, 4.0)
    t, truth = result.times, result.quadrotor_state[:, 6:9]
    sensing = scenario.sensing
    for name, sensor, sigmas in (
        ("satellite_measurement", sensing.satellite, np.array([0.3, 0.3, 0.5])),
        ("vision_measurement", sensing.vision, np.full(3, sensing.vision.sigma_m)),
    ):
        block = result.signals[name]
        valid = block[:, 4] > 0.5
        times, first = np.unique(block[valid, 3], return_index=True)
        # One sample per period, each received a latency after it was taken.
        np.testing.assert_allclose(np.diff(times), 1.0 / sensor.rate_hz, atol=1e-9)
        received = t[valid][first]
        assert np.all(received >= times + sensor.latency_s - 1e-9)
        assert np.all(received <= times + sensor.latency_s + 1.0 / sensor.rate_hz + 1e-9)
        # Its error against the truth at the sample time has the stated sigma.
        error = block[valid][first, :3] - np.column_stack(
            [np.interp(times, t, truth[:, i]) for i in range(3)]
        )
        ratio = error.std(axis=0) / sigmas
        assert np.all((ratio > 0.6) & (ratio < 1.5)), (name, ratio)
    # The camera sees the quadrotor only within its range of the shoulder.
    vision = result.signals["vision_measurement"]
    seen = vision[:, 4] > 0.5
    at_sample = np.column_stack([np.interp(vision[seen, 3], t, truth[:, i]) for i in range(3)])
    distance = np.linalg.norm(at_sample - SHOULDER, axis=1)
    assert seen.any() and distance.max() <= sensing.vision.range_m + 1e-6
    # Exact sensing logs no measurement: zeros, never valid.
    exact = run_scenario(paper_scenario, 0.5)
    for name in ("satellite_measurement", "vision_measurement"):
        np.testing.assert_array_equal(exact.signals[name], 0.0)


def test_exact_sensing_holds_no_sensor_and_estimated_holds_them(paper_scenario):
    assert not MakeRecoveryDiagram(paper_scenario).HasSubsystemNamed(ESTIMATOR)
    diagram = MakeRecoveryDiagram(LoadScenario(scenario_name="paper", data=ESTIMATED))
    assert diagram.HasSubsystemNamed(ESTIMATOR) and diagram.HasSubsystemNamed(SATELLITE_SENSOR)
    context = diagram.CreateDefaultContext()
    SetInitialConditions(diagram, context, LoadScenario(scenario_name="paper", data=ESTIMATED))


@pytest.mark.parametrize(
    "sensing, message",
    [
        ("{model: guessed}", r"sensing\.model must be one of \['exact', 'estimated'\]"),
        ("{satellite: {grade: ppp}}", r"sensing\.satellite\.grade must be one of"),
        ("{satellite: {rate_hz: 0.0}}", r"sensing\.satellite\.rate_hz must be in"),
        ("{vision: {latency_s: 0.05}}", r"sensing\.vision\.latency_s must be a whole number"),
        ("{inertial: {latency_s: -0.005}}", r"sensing\.inertial\.latency_s must be a whole"),
        ("{vision: {sigma_m: -0.01}}", r"sensing\.vision\.sigma_m must be non-negative"),
        ("{vision: {range_m: 0.0}}", r"sensing\.vision\.sigma_m and range_m must be positive"),
        ("{estimator: {initial_sigma: [1.0, 0.0, 1.0]}}", r"initial_sigma must be 3 positive"),
        ("{estimator: {rate_hz: 1.0e6}}", r"sensing\.estimator\.rate_hz must be in"),
        ("{satellite: {rate_hz: 200.0, latency_s: 0.1}}", r"faster than the estimator's 100 Hz"),
        ("{vision: {latency_s: 33.33333333333333}}", r"sensing\.vision\.latency_s must be a whole"),
        ("{estimator: {acceleration_noise: 0.0}}", r"acceleration_noise must be positive"),
    ],
)
def test_bad_sensing_is_refused_naming_the_field(sensing, message):
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(scenario_name="paper", data=f"sensing: {sensing}\n")


def test_the_discrete_model_is_van_loans_of_the_continuous_one():
    """F and Q of model/estimation.py against scipy's matrix exponential
    (Van Loan 1978) of p' = v, v' = b + w_a, b' = w_b."""
    from scipy.linalg import expm

    from recovery_drake.model.estimation import process_noise, transition

    q_a, q_b, dt = 0.3, 0.02, 0.07
    zero, eye = np.zeros((3, 3)), np.eye(3)
    A = np.block([[zero, eye, zero], [zero, zero, eye], [zero, zero, zero]])
    G = np.block([[zero, zero], [eye, zero], [zero, eye]])
    W = np.diag([q_a] * 3 + [q_b] * 3)
    n = 9
    M = np.block([[-A, G @ W @ G.T], [np.zeros((n, n)), A.T]]) * dt
    C = expm(M)
    Phi = C[n:, n:].T
    Q = Phi @ C[:n, n:]
    F, _ = transition(dt)
    np.testing.assert_allclose(F, Phi, atol=1e-14)
    np.testing.assert_allclose(process_noise(dt, q_a, q_b), Q, rtol=1e-9, atol=1e-15)


def test_the_filters_covariance_converges_to_the_riccati_solution():
    """Predict and update with position fixes every dt: the prior covariance
    tends to the discrete Riccati equation's solution (Drake's), which holds
    R and Q as given (so a mis-scaled R or Q fails here)."""
    from pydrake.math import DiscreteAlgebraicRiccatiEquation

    from recovery_drake.model.estimation import (
        H_POSITION,
        axes_of,
        predict,
        process_noise,
        state_of,
        transition,
        update_position,
    )

    q_a, q_b, dt = 0.05, 0.01, 0.1
    R = np.diag([0.3, 0.3, 0.5]) ** 2
    F, _ = transition(dt)
    expected = DiscreteAlgebraicRiccatiEquation(F.T, H_POSITION.T, process_noise(dt, q_a, q_b), R)
    X, P = axes_of(np.zeros(9), np.eye(9))
    for _ in range(2000):
        X, P = predict(X, P, np.zeros(3), dt, q_a, q_b)
        _, prior = state_of(X, P)
        X, P = update_position(X, P, np.zeros(3), np.diag(R))
    np.testing.assert_allclose(prior, expected, rtol=1e-7, atol=1e-12)


def test_fig7_draws_the_estimate_its_band_and_the_handover(tmp_path):
    import matplotlib.pyplot as plt

    from recovery_drake.report.figures import figure7_estimate

    result = run_scenario(LoadScenario(scenario_name="paper", data=ESTIMATED), 5.0)
    figure = figure7_estimate(result)
    axes = figure.axes
    assert len(axes) == 6
    labels = [text.get_text() for text in axes[0].get_legend().get_texts()]
    assert "estimate" in labels and "truth" in labels
    assert "satellite" in labels and "camera" in labels
    assert any(label.startswith("vision from ") for label in labels)
    # The band is the estimate +- 2 sigma: its widest at the start (2 x 1 m prior).
    band = axes[1].collections[0].get_paths()[0].vertices
    assert band[:, 1].max() == pytest.approx(2.0, rel=0.05)
    figure.savefig(tmp_path / "fig7.png")
    plt.close(figure)


def test_held_the_filter_knows_the_grippers_pull():
    """The wrist's force sensor gives the filter the gripper's force: the ramp
    of the thrust to idle does not read as a fall (it did: 85 mm of error)."""
    scenario = LoadScenario(
        scenario_name="paper", data=ESTIMATED + "grasp: {model: spring_damper}\n"
    )
    result = run_scenario(scenario, 9.0)
    assert result.outcome == "held"
    error = np.linalg.norm(
        result.signals["estimate"][:, 0:3] - result.quadrotor_state[:, 6:9], axis=1
    )
    held = result.times > result.capture_time_s
    assert error[held].max() < 0.02
    # The bias (the forces the filter does not know) stays near zero through the ramp.
    assert np.abs(result.signals["estimate"][held, 6:9]).max() < 1.0
