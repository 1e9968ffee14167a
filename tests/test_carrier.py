"""Carrier manoeuvres: the fictitious force -m a_C in the carrier frame, checked
against the same run in an inertial frame and against a plant with gravity g - a_C."""

import dataclasses

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from recovery_drake.model import frames
from recovery_drake.model.carrier import (
    carrier_acceleration,
    carrier_displacement,
    carrier_velocity_change,
)
from recovery_drake.model.state import POSITION, VELOCITY
from recovery_drake.scenario import LoadScenario, ScenarioError
from recovery_drake.systems.arm_plant import AddRecoveryArm, MakeArmPlant
from recovery_drake.systems.carrier import ArmCarrierForces, manoeuvre_table
from recovery_drake.systems.compiled import CompiledCascadeController, CompiledQuadrotor
from recovery_drake.systems.diagrams import MakeRecoveryDiagram, scenario_desired_state
from recovery_drake.systems.names import ARM_CARRIER_FORCES, CARRIER_INERTIAL_FORCE
from recovery_drake.systems.simulation import run_scenario

# A climb of 2 m/s over 2 s from t = 1 s, and a 1 m/s sideways bump.
MANOEUVRES = """
carrier_manoeuvres:
  - {start_s: 1.0, duration_s: 2.0, peak_acceleration_m_per_s2: [0.0, 0.0, -2.0]}
  - {start_s: 2.0, duration_s: 1.0, peak_acceleration_m_per_s2: [0.0, 2.0, 0.0]}
"""


def _scenario(extra=""):
    return LoadScenario(scenario_name="paper", data=MANOEUVRES + extra)


def test_the_bump_integrates_to_its_velocity_change_and_displacement():
    from scipy.integrate import quad

    table = manoeuvre_table(_scenario())
    for t in (0.5, 1.7, 2.5, 3.2, 6.0):
        for axis in range(3):
            # The bumps' ends (1, 2, 3 s) are where the integrands' shapes change.
            breaks = [b for b in (1.0, 2.0, 3.0) if b < t]
            a, v = (
                quad(lambda s, f=f, i=axis: f(s, table)[i], 0, t, points=breaks or None, limit=200)[
                    0
                ]
                for f in (carrier_acceleration, carrier_velocity_change)
            )
            assert carrier_velocity_change(t, table)[axis] == pytest.approx(a, abs=1e-9)
            assert carrier_displacement(t, table)[axis] == pytest.approx(v, abs=1e-9)
    # The climb: 2 m/s^2 peak over 2 s is 2 m/s up (-z) once over.
    np.testing.assert_allclose(carrier_velocity_change(4.0, table), [0, 1.0, -2.0])


class _SeenFromTheCarrier(LeafSystem):
    """The inertial 12-state re-expressed relative to the carrier: p - p_C(t), v - v_C(t)."""

    def __init__(self, table):
        super().__init__()
        self._table = table
        self._input = self.DeclareVectorInputPort("x_I", 12)
        self.DeclareVectorOutputPort("x_N", BasicVector(12), self._calc)

    def _calc(self, context, output):
        x = self._input.Eval(context).copy()
        t = context.get_time()
        x[POSITION] -= carrier_displacement(t, self._table)
        x[VELOCITY] -= carrier_velocity_change(t, self._table)
        output.SetFromVector(x)


# Both manoeuvres are over by 3 s.
DURATION_S = 3.5


def test_the_quadrotor_in_the_carrier_frame_is_the_inertial_run_seen_from_the_carrier():
    """Inertial frame I (N's axes at t = 0; the carrier starts at rest in it):
    no fictitious force, and the controller sees the state relative to the
    carrier.  Carrier frame N: the fictitious force -m a_C.  The same run."""
    scenario = _scenario()
    table = manoeuvre_table(scenario)
    builder = DiagramBuilder()
    quadrotor = builder.AddSystem(
        CompiledQuadrotor(
            parameters=scenario.quadrotor,
            horizontal_model=scenario.horizontal_model,
            default_state=scenario.quadrotor_initial_state.to_vector(),
        )
    )
    controller = builder.AddSystem(
        CompiledCascadeController(
            gains=scenario.cascade_gains,
            mass_kg=scenario.quadrotor.mass_kg,
            horizontal_model=scenario.horizontal_model,
        )
    )
    seen = builder.AddSystem(_SeenFromTheCarrier(table))
    target = builder.AddSystem(ConstantVectorSource(scenario_desired_state(scenario)))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(3)))
    builder.Connect(quadrotor.get_state_output_port(), seen.get_input_port())
    builder.Connect(seen.get_output_port(), controller.get_quadrotor_state_input_port())
    builder.Connect(target.get_output_port(), controller.get_desired_state_input_port())
    builder.Connect(
        controller.get_thrust_and_torques_output_port(),
        quadrotor.get_thrust_and_torques_input_port(),
    )
    builder.Connect(zero.get_output_port(), quadrotor.get_external_force_input_port())
    log = LogVectorOutput(seen.get_output_port(), builder, publish_period=scenario.log_period_s)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(1e-9)
    simulator.AdvanceTo(DURATION_S)
    inertial = log.FindLog(simulator.get_context()).data().T

    accurate = _scenario("simulator_config: {accuracy: 1.0e-9, max_step_size: 0.01}\n")
    carrier = run_scenario(accurate, DURATION_S)
    assert carrier.quadrotor_state.shape == inertial.shape
    np.testing.assert_allclose(carrier.quadrotor_state, inertial, rtol=0, atol=1e-6)
    # The manoeuvres moved the run: the climb is felt as a push down (+z).
    calm = run_scenario(LoadScenario(scenario_name="paper"), DURATION_S)
    pressed = carrier.quadrotor_state[:, 8] - calm.quadrotor_state[:, 8]
    assert pressed.max() > 0.05 and pressed.max() > -5 * pressed.min()


def test_the_arms_generalized_force_is_that_of_gravity_g_minus_a():
    """tau(q, t) equals the gravity forces of a plant whose gravity is g - a_C,
    less those of the plant's own g, at random joint angles."""
    scenario = _scenario()
    X_NA = scenario.arm_mount.GetDeterministicValue()
    plant = MakeArmPlant(X_NA)
    forces = ArmCarrierForces(plant, scenario)
    t = 2.5  # the climb's peak (a = 2 m/s^2 up) and the sideways bump's
    a_N = carrier_acceleration(t, manoeuvre_table(scenario))
    shifted = MultibodyPlant(0.0)
    AddRecoveryArm(shifted, frames.X_WA_from_mount(X_NA))
    shifted.mutable_gravity_field().set_gravity_vector(
        frames.gravity_in_world() - frames.R_WN.matrix() @ a_N
    )
    shifted.Finalize()
    rng = np.random.default_rng(3)
    context = forces.CreateDefaultContext()
    context.SetTime(t)
    for q in rng.uniform(-3, 3, (10, 3)):
        forces.get_input_port().FixValue(context, np.concatenate([q, np.zeros(3)]))
        tau = forces.get_output_port().Eval(context)
        expected = []
        for model in (shifted, plant):
            model_context = model.CreateDefaultContext()
            model.SetPositions(model_context, q)
            expected.append(model.CalcGravityGeneralizedForces(model_context))
        np.testing.assert_allclose(tau, expected[0] - expected[1], rtol=0, atol=1e-12)


def test_both_backends_give_the_same_run_with_manoeuvres():
    runs = [run_scenario(_scenario(f"systems: {b}\n"), DURATION_S) for b in ("compiled", "python")]
    assert np.abs(runs[0].trajectory_table() - runs[1].trajectory_table()).max() < 1e-9


def test_the_diagram_holds_the_manoeuvres_and_the_paper_none(paper_scenario):
    diagram = MakeRecoveryDiagram(_scenario())
    assert diagram.HasSubsystemNamed(CARRIER_INERTIAL_FORCE)
    assert diagram.HasSubsystemNamed(ARM_CARRIER_FORCES)
    paper = MakeRecoveryDiagram(paper_scenario)
    assert not paper.HasSubsystemNamed(CARRIER_INERTIAL_FORCE)


def test_the_air_velocity_follows_the_carriers_velocity():
    scenario = _scenario(
        "air: {carrier_velocity_m_per_s: [5.0, 0, 0], rotor_drag_per_s: [0.3, 0.3, 0.1]}\n"
    )
    result = run_scenario(scenario, 4.0)
    table = manoeuvre_table(scenario)
    expected = np.array([[-5.0, 0, 0] - carrier_velocity_change(t, table) for t in result.times])
    np.testing.assert_allclose(result.signals["air_velocity"], expected, atol=1e-12)
    # The force logged is the drag plus -m a_C.
    assert np.abs(result.signals["quadrotor_external_force"][:, 2]).max() > 2.0


@pytest.mark.parametrize(
    "manoeuvre, message",
    [
        ("{start_s: 20.0}", r"carrier_manoeuvres\[0\] runs from 20 s to 22 s: it must lie within"),
        ("{start_s: 14.5, duration_s: 5.0}", r"runs from 14\.5 s to 19\.5 s: it must lie within"),
        ("{start_s: -1.0}", r"carrier_manoeuvres\[0\] runs from -1 s"),
        ("{duration_s: 0.0}", r"carrier_manoeuvres\[0\]\.duration_s must be at least 0\.1 s"),
        ("{peak_acceleration_m_per_s2: [0, 0, 0]}", r"must be non-zero and at most 19\.62"),
        ("{peak_acceleration_m_per_s2: [30, 0, 0]}", r"must be non-zero and at most 19\.62"),
        ("{peak_acceleration_m_per_s2: [1, 0]}", r"must have 3 numbers"),
    ],
)
def test_bad_manoeuvres_are_refused_naming_the_field(manoeuvre, message):
    with pytest.raises(ScenarioError, match=message):
        LoadScenario(scenario_name="paper", data=f"carrier_manoeuvres: [{manoeuvre}]\n")


def test_overlapping_manoeuvres_are_held_to_2_g_together():
    data = (
        "carrier_manoeuvres: [{start_s: 1.0, peak_acceleration_m_per_s2: [0, 0, -15]}, "
        "{start_s: 1.0, peak_acceleration_m_per_s2: [0, 0, -15]}]\n"
    )
    with pytest.raises(ScenarioError, match=r"carrier_manoeuvres overlap to 30 m/s\^2"):
        LoadScenario(scenario_name="paper", data=data)
    # Apart, the same two are fine.
    LoadScenario(scenario_name="paper", data=data.replace("start_s: 1.0", "start_s: 5.0", 1))


def test_a_shorter_run_is_refused_if_a_manoeuvre_would_outlast_it():
    scenario = _scenario()
    with pytest.raises(ScenarioError, match=r"for a run of 2\.5 s: carrier_manoeuvres\[0\] runs"):
        run_scenario(scenario, 2.5)


def test_overlapping_bumps_are_caught_between_their_middles_on_a_long_run():
    """Offset by T/3, two equal bumps sum to 1.5 times their peak between their
    middles (1.25 times at each middle): the check samples every bump."""
    data = (
        "duration_s: 10000.0\ncarrier_manoeuvres: ["
        "{start_s: 9.0, duration_s: 3.0, peak_acceleration_m_per_s2: [0, 0, -14.71]}, "
        "{start_s: 10.0, duration_s: 3.0, peak_acceleration_m_per_s2: [0, 0, -14.71]}]\n"
    )
    with pytest.raises(ScenarioError, match=r"overlap to 22\.06 m/s\^2"):
        LoadScenario(scenario_name="paper", data=data)


def test_a_carrier_that_slows_to_the_winds_speed_is_summarised():
    """The settle reference is the hover in the final air: here the carrier ends
    moving with the wind, so no gust or turbulence can be met there, and the
    summary must not validate the final air as a scenario of its own."""
    from recovery_drake.report.summary import final_air, summarize

    realistic = LoadScenario(scenario_name="realistic")
    slowing = dataclasses.replace(
        realistic,
        carrier_manoeuvres=[
            dataclasses.replace(
                realistic.carrier_manoeuvres[0],
                start_s=10.0,
                peak_acceleration_m_per_s2=[-3.0, 1.0, 0.0],
            )
        ],
    )
    final = final_air(slowing)
    np.testing.assert_allclose(final.air.airspeed(), np.linalg.norm([0.0, 1.5, 0.0]), atol=1e-9)
    summary = summarize(run_scenario(slowing, 12.5))
    assert summary["settle_reference"] == "hover"
