"""Dryden turbulence (MIL-F-8785C): the filters, their spectrum, the seed."""

import subprocess
import sys

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput
from scipy.signal import welch

from recovery_drake.model import frames
from recovery_drake.model.turbulence import (
    COMPONENTS,
    FOOT_M,
    KNOT_M_PER_S,
    DrydenParameters,
    dryden_filter,
    dryden_spectrum,
    low_altitude_parameters,
    stationary_covariance,
)
from recovery_drake.scenario import LoadScenario, Scenario, ScenarioError
from recovery_drake.systems.aerodynamics import (
    AddDrydenTurbulence,
    SeedDrydenTurbulence,
    dryden_state_space,
)
from recovery_drake.systems.diagrams import MakeQuadrotorControlDiagram, MakeRecoveryDiagram
from recovery_drake.systems.names import DRYDEN_TURBULENCE
from recovery_drake.systems.simulation import run_scenario

# The carrier flies north at 8 m/s through still air; custom turbulence whose
# filter time constants (2.5 s, 2.5 s, 1.25 s) a long run samples often.
SIGMA = np.array([1.0, 0.8, 0.5])
LENGTHS = np.array([20.0, 20.0, 10.0])
AIRSPEED = 8.0
TURBULENT = """
air:
  carrier_velocity_m_per_s: [8.0, 0.0, 0.0]
  rotor_drag_per_s: [0.4, 0.4, 0.1]
  turbulence:
    intensity: custom
    sigma_m_per_s: [1.0, 0.8, 0.5]
    scale_length_m: [20.0, 20.0, 10.0]
    noise_sample_period_s: 0.02
"""


def _scenario(extra: str = "") -> Scenario:
    return LoadScenario(scenario_name="paper", data=TURBULENT + extra)


def test_low_altitude_parameters_follow_mil_f_8785c():
    # At 100 ft: L_w = 100 ft, L_u = 100 / (0.177 + 0.0823)^1.2 ft = 505 ft;
    # moderate: sigma_w = 0.1 * 30 kt, sigma_u = sigma_w / 0.2593^0.4.
    p = low_altitude_parameters("moderate", 100 * FOOT_M)
    assert p.scale_length_m[2] == pytest.approx(100 * FOOT_M)
    assert p.scale_length_m[0] / FOOT_M == pytest.approx(505.2, abs=0.1)
    assert p.sigma_m_per_s[2] == pytest.approx(3.0 * KNOT_M_PER_S)
    assert p.sigma_m_per_s[0] / p.sigma_m_per_s[2] == pytest.approx(1.7158, abs=1e-4)
    assert p.sigma_m_per_s[0] == p.sigma_m_per_s[1] and p.scale_length_m[0] == p.scale_length_m[1]


def test_the_filters_are_spectral_factors_of_the_dryden_spectra():
    """|H(j w)|^2 / pi (unit-intensity white noise in) is Phi(w) exactly."""
    parameters = DrydenParameters(tuple(SIGMA), tuple(LENGTHS))
    A, B, C = dryden_filter(parameters, AIRSPEED)
    for omega in np.geomspace(1e-3, 1e3, 61):
        H = C @ np.linalg.solve(1j * omega * np.eye(A.shape[0]) - A, B)
        for i, component in enumerate(COMPONENTS):
            expected = dryden_spectrum(omega, SIGMA[i], LENGTHS[i], AIRSPEED, component)
            assert abs(H[i, i]) ** 2 / np.pi == pytest.approx(expected, rel=1e-12)
            others = [j for j in range(3) if j != i]
            assert np.all(H[i, others] == 0)


def test_the_stationary_variance_is_sigma_squared():
    for intensity in ("light", "moderate", "severe"):
        parameters = low_altitude_parameters(intensity, 30.0)
        A, B, C = dryden_filter(parameters, AIRSPEED)
        P = stationary_covariance(A, B)
        np.testing.assert_allclose(
            np.diag(C @ P @ C.T), np.square(parameters.sigma_m_per_s), rtol=1e-10
        )


def test_the_turbulence_axes_stream_with_the_air():
    # The air streams south through N (the carrier flies north): u along -x_N.
    R_NG = frames.R_NG_turbulence_axes([-8.0, 0.0, 0.5])
    np.testing.assert_allclose(R_NG[:, 0], [-1, 0, 0])
    np.testing.assert_allclose(R_NG[:, 2], [0, 0, 1])
    assert np.linalg.det(R_NG) == pytest.approx(1.0)
    np.testing.assert_allclose(R_NG.T @ R_NG, np.eye(3), atol=1e-15)


def _turbulence_record(scenario: Scenario, duration_s: float, period_s: float):
    """The turbulence of a scenario alone, logged every period_s (3, N)."""
    builder = DiagramBuilder()
    port = AddDrydenTurbulence(builder, scenario.air)
    logger = LogVectorOutput(port, builder, publish_period=period_s)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    SeedDrydenTurbulence(diagram, context, scenario.air, scenario.random_seed)
    simulator.AdvanceTo(duration_s)
    return logger.FindLog(context).data()


@pytest.fixture(scope="module")
def long_record():
    """8000 s of turbulence (3200 time constants of u), sampled at 10 Hz."""
    return _turbulence_record(_scenario(), 8000.0, 0.1)


def test_a_long_runs_welch_spectrum_is_the_dryden_spectrum(long_record):
    """Welch's estimate over 6 octaves, 0.05 to 3.2 rad/s (the noise is held
    0.02 s, so it is white to 1 % up to 3.2 rad/s): each octave's power within
    20 % of the analytic one.  With 2048-sample segments, 780 of them half
    overlapped, an octave's estimate has a relative error of about 1/sqrt(780
    x its bins): 3.6 % at the lowest octave (1 bin), so 20 % is 5 sigma."""
    # The record is along N; the air streams along -x_N, so u, v, w are
    # -x_N, -y_N, z_N: the spectra do not see the signs.
    frequencies, power = welch(long_record, fs=10.0, nperseg=2048, axis=1)
    omega = 2 * np.pi * frequencies[1:]
    one_sided_per_rad = power[:, 1:] / (2 * np.pi)
    edges = 0.05 * 2.0 ** np.arange(7)
    for i, component in enumerate(COMPONENTS):
        analytic = dryden_spectrum(omega, SIGMA[i], LENGTHS[i], AIRSPEED, component)
        for low, high in zip(edges[:-1], edges[1:], strict=True):
            band = (omega >= low) & (omega < high)
            assert band.sum() >= 1
            ratio = one_sided_per_rad[i, band].sum() / analytic[band].sum()
            assert ratio == pytest.approx(1.0, abs=0.2), (component, low, ratio)


def test_a_long_runs_variance_is_sigma_squared(long_record):
    """8000 s is 1600 to 3200 correlation times: the variance's relative
    error is about sqrt(2 / 1600) = 3.5 %; 12 % is over 3 sigma."""
    np.testing.assert_allclose(long_record.var(axis=1), SIGMA**2, rtol=0.12)
    assert np.abs(long_record.mean(axis=1)).max() < 0.1


def test_the_same_seed_gives_the_same_wind_bit_for_bit():
    scenario = _scenario()
    first = _turbulence_record(scenario, 30.0, 0.05)
    again = _turbulence_record(scenario, 30.0, 0.05)
    np.testing.assert_array_equal(first, again)
    other = _turbulence_record(_scenario("random_seed: 1\n"), 30.0, 0.05)
    assert np.abs(first - other).max() > 0.1


RUN_IN_A_FRESH_PROCESS = """
import sys
import numpy as np
from recovery_drake.scenario import LoadScenario
from recovery_drake.systems.simulation import run_scenario
scenario = LoadScenario(scenario_name="paper", data=sys.stdin.read())
np.save(sys.argv[1], run_scenario(scenario, 3.0).quadrotor_state)
"""


def test_a_turbulent_run_is_bit_identical_in_another_process(tmp_path):
    """The seed alone fixes the run: not the process, not what ran before."""
    run_scenario(_scenario("random_seed: 5\n"), 1.0)  # an unrelated run first
    here = run_scenario(_scenario(), 3.0).quadrotor_state
    path = tmp_path / "there.npy"
    subprocess.run(
        [sys.executable, "-c", RUN_IN_A_FRESH_PROCESS, str(path)],
        input=TURBULENT,
        text=True,
        check=True,
    )
    np.testing.assert_array_equal(np.load(path), here)


def test_turbulence_moves_the_quadrotor_and_both_backends_agree():
    scenario = _scenario()
    compiled = run_scenario(scenario, 3.0)
    python = run_scenario(
        LoadScenario(scenario_name="paper", data=TURBULENT + "systems: python\n"), 3.0
    )
    assert np.abs(compiled.quadrotor_state - python.quadrotor_state).max() < 1e-9
    calm = LoadScenario(
        scenario_name="paper",
        data=TURBULENT.replace("intensity: custom", "intensity: none")
        .replace("[1.0, 0.8, 0.5]", "[]")
        .replace("[20.0, 20.0, 10.0]", "[]")
        .replace("noise_sample_period_s: 0.02", "noise_sample_period_s: 0.01"),
    )
    steady = run_scenario(calm, 3.0)
    assert np.abs(compiled.quadrotor_state[:, 6:9] - steady.quadrotor_state[:, 6:9]).max() > 0.01


def test_the_analysis_loop_leaves_the_random_turbulence_out():
    scenario = _scenario()
    assert MakeRecoveryDiagram(scenario).HasSubsystemNamed(DRYDEN_TURBULENCE)
    assert not MakeQuadrotorControlDiagram(scenario).HasSubsystemNamed(DRYDEN_TURBULENCE)


def test_the_filters_output_along_N():
    A, B, C = dryden_state_space(_scenario().air)
    # u (the first filter state's output) streams along -x_N.
    assert C[0, 0] < 0 and C[1, 0] == 0 and C[2, 0] == 0


@pytest.mark.parametrize(
    "turbulence, message",
    [
        (
            "{intensity: custom, sigma_m_per_s: [-1, 1, 1], scale_length_m: [20, 20, 10]}",
            r"air\.turbulence\.sigma_m_per_s must be non-negative",
        ),
        (
            "{intensity: custom, sigma_m_per_s: [1, 1, 1], scale_length_m: [20, -2, 10]}",
            r"air\.turbulence\.scale_length_m must be positive",
        ),
        (
            "{intensity: custom, sigma_m_per_s: [0, 0, 0], scale_length_m: [20, 20, 10]}",
            r"not all zero",
        ),
        (
            "{intensity: custom, sigma_m_per_s: [1, 1], scale_length_m: [20, 20, 10]}",
            r"air\.turbulence\.sigma_m_per_s must hold 3 numbers",
        ),
        (
            "{intensity: light, sigma_m_per_s: [1, 1, 1]}",
            r"air\.turbulence\.sigma_m_per_s is used only with intensity custom",
        ),
        ("{intensity: gale}", r"air\.turbulence\.intensity must be one of"),
        ("{intensity: light, altitude_m: 1.0}", r"air\.turbulence\.altitude_m must be in"),
        ("{intensity: light, altitude_m: 2000.0}", r"air\.turbulence\.altitude_m must be in"),
        (
            "{intensity: light, noise_sample_period_s: 0.0}",
            r"air\.turbulence\.noise_sample_period_s must be in",
        ),
        (
            "{intensity: custom, sigma_m_per_s: [1, 1, 1], scale_length_m: [2, 2, 1], "
            "noise_sample_period_s: 0.05}",
            r"air\.turbulence\.noise_sample_period_s = 0\.05 s is not white",
        ),
    ],
)
def test_bad_turbulence_is_refused_naming_the_field(turbulence, message):
    data = (
        "air: {carrier_velocity_m_per_s: [8.0, 0, 0], rotor_drag_per_s: [0.4, 0.4, 0.1], "
        f"turbulence: {turbulence}}}\n"
    )
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(scenario_name="paper", data=data)


def test_turbulence_needs_drag_and_an_airspeed():
    with pytest.raises(ScenarioError, match=r"air\.turbulence has no effect without drag"):
        LoadScenario(
            scenario_name="paper",
            data="air: {carrier_velocity_m_per_s: [8.0, 0, 0], turbulence: {intensity: light}}\n",
        )
    with pytest.raises(ScenarioError, match=r"Dryden's model needs at least 1 m/s"):
        LoadScenario(
            scenario_name="paper",
            data="air: {rotor_drag_per_s: [0.4, 0.4, 0.1], turbulence: {intensity: light}}\n",
        )


@pytest.mark.parametrize("seed", ["-1", "1.5", "true", "'3'"])
def test_a_bad_seed_is_refused_naming_the_field(seed):
    with pytest.raises(ScenarioError, match=r"random_seed"):
        LoadScenario(scenario_name="paper", data=f"random_seed: {seed}\n")
