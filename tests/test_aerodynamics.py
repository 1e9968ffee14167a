"""The air model: air velocity in the carrier frame and linear rotor drag."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.primitives import Linearize

from recovery_drake.model import frames
from recovery_drake.model.aerodynamics import (
    DragParameters,
    air_velocity_in_carrier_frame,
    rotor_drag_force,
)
from recovery_drake.model.state import POSITION, QuadrotorState
from recovery_drake.report.summary import summarize
from recovery_drake.scenario import LoadScenario, ScenarioError
from recovery_drake.systems.diagrams import MakeQuadrotorControlDiagram, MakeRecoveryDiagram
from recovery_drake.systems.names import AERODYNAMIC_DRAG, AIR_VELOCITY
from recovery_drake.systems.simulation import run_scenario

# A quadrotor holding the paper's rally point while the carrier flies north at
# 1 m/s through still air: a 1 m/s headwind in N.
HEADWIND = """
quadrotor_initial_state:
  euler_angles_rad: [0.0, 0.0, 0.0]
  position_m: [0.5, 0.5, 0.5]
air:
  carrier_velocity_m_per_s: [1.0, 0.0, 0.0]
  rotor_drag_per_s: [0.3, 0.3, 0.0]
"""


def test_R_NB_matrix_is_R_NB_from_euler():
    rng = np.random.default_rng(10)
    for phi, theta, psi in rng.uniform(-3, 3, (20, 3)):
        np.testing.assert_allclose(
            frames.R_NB_matrix(phi, theta, psi),
            frames.R_NB_from_euler(phi, theta, psi).matrix(),
            rtol=0,
            atol=1e-15,
        )


def test_air_moves_through_the_carrier_frame_at_wind_minus_carrier_velocity():
    np.testing.assert_array_equal(
        air_velocity_in_carrier_frame([2.0, 0.0, 0.0], [8.0, 1.0, 0.0]), [-6.0, -1.0, 0.0]
    )


def test_rotor_drag_acts_along_the_body_axes():
    parameters = DragParameters.Zero()
    parameters.mass, parameters.d_x, parameters.d_y, parameters.d_z = 2.0, 0.5, 0.1, 0.0
    x = QuadrotorState.Zero()
    x.vx = 3.0
    # Level, flying north in still air: -m d_x v along north.
    np.testing.assert_allclose(rotor_drag_force(x[:], np.zeros(3), parameters[:]), [-3.0, 0, 0])
    # Yawed 90 deg, the body's y axis points north: -m d_y v.
    x.psi = np.pi / 2
    np.testing.assert_allclose(
        rotor_drag_force(x[:], np.zeros(3), parameters[:]), [-0.6, 0, 0], atol=1e-15
    )
    # Moving with the air: no drag.
    np.testing.assert_allclose(
        rotor_drag_force(x[:], [3.0, 0.0, 0.0], parameters[:]), np.zeros(3), atol=1e-15
    )


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_headwind_leaves_the_offset_the_horizontal_loop_predicts(backend):
    """No integral action in eqs (14): the drag's steady push a = d_x v_air
    balances the tilt's acceleration g u_xd = g K_xy_p (x_d - x)."""
    scenario = LoadScenario(scenario_name="paper", data=HEADWIND + f"systems: {backend}\n")
    result = run_scenario(scenario, 25.0)
    offset = result.quadrotor_state[-1, POSITION] - np.array(scenario.rally_point_m)
    d_x = scenario.air.rotor_drag_per_s[0]
    v_air = air_velocity_in_carrier_frame(
        scenario.air.mean_wind_m_per_s, scenario.air.carrier_velocity_m_per_s
    )
    predicted = d_x * v_air[0] / (frames.GRAVITY_M_PER_S2 * scenario.cascade_gains.K_xy[0])
    assert predicted == pytest.approx(-0.1223, abs=1e-4)
    assert offset[0] == pytest.approx(predicted, rel=0.02)
    # The tilted body's x axis has a vertical part: a 3 mm sag, which the
    # altitude loop's K_z_p = 3.16 leaves of the drag's 0.015 N vertical part.
    assert abs(offset[1]) < 1e-6 and 0 < offset[2] < 5e-3


def test_both_backends_give_the_same_run_with_drag():
    scenario = LoadScenario(
        scenario_name="paper",
        data="air: {mean_wind_m_per_s: [0.5, -1.0, 0.2], carrier_velocity_m_per_s: [3.0, 0, 0], "
        "rotor_drag_per_s: [0.4, 0.3, 0.1]}\n",
    )
    python, compiled = (
        run_scenario(dataclasses.replace(scenario, systems=backend), 8.0)
        for backend in ("python", "compiled")
    )
    for field in ("quadrotor_state", "arm_state", "tip_position"):
        assert np.abs(getattr(python, field) - getattr(compiled, field)).max() < 1e-9
    # The drag moved the run: the paper run's entry is 3.2527 s.
    assert abs(compiled.scope_entry_time_s - 3.2527) > 0.01


def test_the_paper_diagram_holds_no_air_model(paper_scenario):
    diagram = MakeRecoveryDiagram(paper_scenario)
    assert not diagram.HasSubsystemNamed(AIR_VELOCITY)
    assert not diagram.HasSubsystemNamed(AERODYNAMIC_DRAG)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_linearised_drag_damps_the_horizontal_velocity(backend):
    scenario = LoadScenario(
        scenario_name="paper",
        data=f"systems: {backend}\nair: {{rotor_drag_per_s: [0.3, 0.2, 0.1]}}\n",
    )
    diagram = MakeQuadrotorControlDiagram(scenario)
    context = diagram.CreateDefaultContext()
    hover = QuadrotorState.Zero()
    hover.x, hover.y, hover.z = scenario.rally_point_m
    context.SetContinuousState(hover[:])
    A = Linearize(diagram, context).A()
    fields = QuadrotorState.get_fields()
    for velocity, coefficient in zip(("vx", "vy", "vz"), (0.3, 0.2, 0.1), strict=True):
        row = col = fields.index(velocity)
        # d(vdot)/dv: the drag's -d, plus the controller's derivative gain on z.
        extra = 0.0 if velocity != "vz" else -scenario.cascade_gains.K_z[1]
        assert A[row, col] == pytest.approx(-coefficient + extra, abs=1e-9)


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ("air: {rotor_drag_per_s: [0.3, -0.1, 0.0]}", "air.rotor_drag_per_s"),
        ("air: {mean_wind_m_per_s: [5.0, 0.0, 0.0]}", "air.mean_wind_m_per_s"),
        ("air: {carrier_velocity_m_per_s: [8.0, 0.0, 0.0]}", "air.carrier_velocity_m_per_s"),
        ("air: {rotor_drag_per_s: [0.3, 0.1]}", "air.rotor_drag_per_s"),
        ("air: {rotor_drag_per_s: [1.0e6, 0.0, 0.0]}", "air.rotor_drag_per_s must be at most"),
        (
            "air: {carrier_velocity_m_per_s: [1000.0, 0, 0], rotor_drag_per_s: [0.3, 0.3, 0]}",
            "air.carrier_velocity_m_per_s is 1000 m/s",
        ),
    ],
)
def test_bad_air_is_refused_naming_the_field(data, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        LoadScenario(scenario_name="paper", data=data)


def test_analyze_linearises_the_plant_with_its_drag_at_the_downwind_hover():
    from recovery_drake.analysis.analyze import analyze

    scenario = LoadScenario(
        scenario_name="paper",
        data="air: {carrier_velocity_m_per_s: [0.5, 0, 0], rotor_drag_per_s: [0.3, 0.3, 0]}\n",
    )
    analysis = analyze(scenario)
    offset = analysis.quadrotor_operating_point.offset_from_rally_point()
    # d v / (g K_xy_p) downwind (south), as in the simulated headwind.
    assert offset[0] == pytest.approx(-0.3 * 0.5 / (9.81 * 0.25), rel=0.01)
    eigenvalues = np.sort_complex(analysis.quadrotor_open_loop.eigenvalues())
    # The drag damps the two horizontal velocities (-d_x, -d_y); the rest are
    # the plant's integrators.
    assert np.sum(np.abs(eigenvalues + 0.3) < 1e-6) == 2
    assert np.sum(np.abs(eigenvalues) < 1e-6) == len(eigenvalues) - 2


# A carrier at 1 m/s through still air meets a 0.5 m/s gust from the west
# (its air moves east) 2 s in; 2 m of gust take 2 s to build up.
GUSTY = """
quadrotor_initial_state:
  euler_angles_rad: [0.0, 0.0, 0.0]
  position_m: [0.5, 0.5, 0.5]
air:
  carrier_velocity_m_per_s: [1.0, 0.0, 0.0]
  rotor_drag_per_s: [0.3, 0.3, 0.0]
  gusts:
  - {start_s: 2.0, length_m: 2.0, amplitude_m_per_s: 0.5, direction: [0.0, 2.0, 0.0]}
"""


def _mil_f_8785c_gust(t, start, length, amplitude, airspeed):
    """MIL-F-8785C's 1-cosine discrete gust, written out again for the test."""
    x = airspeed * (np.asarray(t) - start)
    shape = np.where(x < 0, 0.0, 0.5 * amplitude * (1 - np.cos(np.pi * x / length)))
    return np.where(x > length, amplitude, shape)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_the_gust_has_the_1_cosine_shape(backend):
    from recovery_drake.systems.aerodynamics import gust_table
    from recovery_drake.systems.diagrams import SYSTEM_CLASSES
    from recovery_drake.systems.names import WIND_GUSTS

    scenario = LoadScenario(scenario_name="paper", data=GUSTY)
    gusts = SYSTEM_CLASSES[backend][WIND_GUSTS](
        gusts=gust_table(scenario.air), airspeed_m_per_s=scenario.air.airspeed()
    )
    context = gusts.CreateDefaultContext()
    times = np.linspace(0.0, 5.0, 501)
    samples = []
    for t in times:
        context.SetTime(t)
        samples.append(gusts.get_gust_velocity_output_port().Eval(context).copy())
    samples = np.array(samples)
    expected = _mil_f_8785c_gust(times, 2.0, 2.0, 0.5, 1.0)
    np.testing.assert_allclose(samples[:, 1], expected, rtol=0, atol=1e-15)  # east
    np.testing.assert_array_equal(samples[:, [0, 2]], 0.0)
    assert samples[times.searchsorted(3.0), 1] == pytest.approx(0.25)  # half built
    assert samples[-1, 1] == 0.5


def test_a_gust_moves_the_hover_downwind_of_it_in_both_backends():
    scenario = LoadScenario(scenario_name="paper", data=GUSTY)
    python, compiled = (
        run_scenario(dataclasses.replace(scenario, systems=backend), 25.0)
        for backend in ("python", "compiled")
    )
    for field in ("quadrotor_state", "arm_state", "tip_position"):
        assert np.abs(getattr(python, field) - getattr(compiled, field)).max() < 1e-9
    east = compiled.quadrotor_state[:, POSITION][:, 1] - scenario.rally_point_m[1]
    before = compiled.times < 2.0
    assert np.abs(east[before]).max() < 1e-9  # nothing moves east before the gust
    # The gust's 0.5 m/s east through the drag: d V_m / (g K_xy_p) east.
    predicted = 0.3 * 0.5 / (frames.GRAVITY_M_PER_S2 * scenario.cascade_gains.K_xy[0])
    assert east[-1] == pytest.approx(predicted, rel=0.02)


@pytest.mark.parametrize(
    ("gust", "message"),
    [
        ("{start_s: 14.0, length_m: 10.0}", r"air\.gusts\[0\]\.length_m .* longer than the run"),
        ("{start_s: 15.0}", r"air\.gusts\[0\]\.start_s must be within the run"),
        ("{start_s: -1.0}", r"air\.gusts\[0\]\.start_s must be within the run"),
        ("{direction: [0, 0, 0]}", r"air\.gusts\[0\]\.direction must not be zero"),
        ("{amplitude_m_per_s: -1.0}", r"air\.gusts\[0\]\.amplitude_m_per_s must be in"),
        ("{length_m: 0.0}", r"air\.gusts\[0\]\.length_m must be positive"),
        ("{direction: [1, 0]}", r"air\.gusts\[0\]\.direction must have 3 numbers"),
        ("{gust: 1}", r"air\.gusts\[0\]\.gust is not a field"),
    ],
)
def test_bad_gusts_are_refused_naming_the_field(gust, message):
    data = (
        "air: {carrier_velocity_m_per_s: [5.0, 0, 0], rotor_drag_per_s: [0.3, 0.3, 0], "
        f"gusts: [{gust}]}}\n"
    )
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(scenario_name="paper", data=data)


def test_a_gust_needs_drag_and_an_airspeed():
    with pytest.raises(ScenarioError, match=r"air\.gusts have no effect without drag"):
        LoadScenario(
            scenario_name="paper",
            data="air: {carrier_velocity_m_per_s: [5.0, 0, 0], gusts: [{start_s: 1.0}]}\n",
        )
    with pytest.raises(ScenarioError, match=r"the carrier does not move through the air"):
        LoadScenario(
            scenario_name="paper",
            data="air: {rotor_drag_per_s: [0.3, 0.3, 0], gusts: [{start_s: 1.0}]}\n",
        )


def test_the_air_velocity_is_exported_with_the_air_model():
    scenario = LoadScenario(scenario_name="paper", data=HEADWIND)
    diagram = MakeRecoveryDiagram(scenario)
    context = diagram.CreateDefaultContext()
    np.testing.assert_array_equal(
        diagram.GetOutputPort("air_velocity").Eval(context), [-1.0, 0.0, 0.0]
    )


def test_the_settle_reference_is_the_hover_once_the_gust_has_built_up():
    """A gust holds its speed once built up: the quadrotor settles there."""
    realistic = LoadScenario(scenario_name="realistic")
    air = dataclasses.replace(
        realistic.air, turbulence=dataclasses.replace(realistic.air.turbulence, intensity="none")
    )
    scenario = dataclasses.replace(
        LoadScenario(scenario_name="paper"),
        air=air,
        rally_point_m=realistic.rally_point_m,
        duration_s=20.0,
    )
    summary = summarize(run_scenario(scenario))
    assert summary["quad_settle_time_s"] is not None
    reference = np.array(summary["settle_reference_m"])
    calm_hover = np.array(
        summarize(
            run_scenario(dataclasses.replace(scenario, air=dataclasses.replace(air, gusts=[])), 2.0)
        )["settle_reference_m"]
    )
    # The 1.5 m/s eastward gust moves the hover east by d V / (g K_xy_p).
    shift = air.rotor_drag_per_s[1] * 1.5 / (9.81 * scenario.cascade_gains.K_xy[0])
    assert reference[1] - calm_hover[1] == pytest.approx(shift, rel=0.05)
