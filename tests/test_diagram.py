"""The recovery Diagram: structure, scalar conversion, reuse of one diagram."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from recovery_drake.model.state import QuadrotorState
from recovery_drake.systems.arm_plant import MakeArmPlant
from recovery_drake.systems.diagrams import (
    EXPORTED_OUTPUTS,
    MakeRecoveryDiagram,
    SetInitialConditions,
)
from recovery_drake.systems.names import RECOVERY_DIAGRAM

SUBSYSTEMS = (
    "quadrotor",
    "cascade_controller",
    "rally_point",
    "wind",
    "arm_plant",
    "ik_planner",
    "pd_gravity_controller",
    "capture_monitor",
)


@pytest.fixture(scope="module")
def diagram(paper_scenario):
    return MakeRecoveryDiagram(paper_scenario)


def test_named_subsystems_and_exports(diagram):
    assert diagram.get_name() == RECOVERY_DIAGRAM
    for name in SUBSYSTEMS:
        assert diagram.HasSubsystemNamed(name), name
    exported = {diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())}
    assert exported == set(EXPORTED_OUTPUTS)  # the paper's air is still: no air_velocity
    assert diagram.GetOutputPort("quadrotor_state").size() == 12
    assert diagram.GetOutputPort("arm_state").size() == 6
    assert diagram.num_input_ports() == 0


def test_default_context_is_the_scenario_start(diagram, paper_scenario):
    context = diagram.CreateDefaultContext()
    x = diagram.GetOutputPort("quadrotor_state").Eval(context)
    np.testing.assert_array_equal(x, paper_scenario.quadrotor_initial_state.to_vector())
    np.testing.assert_array_equal(diagram.GetOutputPort("arm_state").Eval(context), np.zeros(6))


def test_whole_diagram_converts_to_autodiff_and_symbolic(diagram):
    autodiff = diagram.ToAutoDiffXd()
    symbolic = diagram.ToSymbolic()
    for converted in (autodiff, symbolic):
        assert converted.HasSubsystemNamed("ik_planner")
        context = converted.CreateDefaultContext()
        derivatives = converted.EvalTimeDerivatives(context).CopyToVector()
        assert len(derivatives) == 12 + 6


def test_derivatives_survive_autodiff_conversion(diagram):
    context = diagram.CreateDefaultContext()
    autodiff = diagram.ToAutoDiffXd()
    ad_context = autodiff.CreateDefaultContext()
    ad_context.SetTimeStateAndParametersFrom(context)
    expected = diagram.EvalTimeDerivatives(context).CopyToVector()
    values = [d.value() for d in autodiff.EvalTimeDerivatives(ad_context).CopyToVector()]
    np.testing.assert_allclose(values, expected, rtol=1e-12, atol=1e-12)


def test_one_diagram_runs_many_simulations(paper_scenario):
    """Engagement lives in the Context, so a fresh context starts afresh."""
    short = dataclasses.replace(paper_scenario, duration_s=4.0)
    diagram = MakeRecoveryDiagram(short)
    planner = diagram.GetSubsystemByName("ik_planner")
    entries = []
    for _ in range(2):
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        context.SetAccuracy(1e-6)
        SetInitialConditions(diagram, context, short)
        assert planner.engagement(planner.GetMyContextFromRoot(context))[0] is False
        simulator.Initialize()
        simulator.AdvanceTo(4.0)
        engaged, entry = planner.engagement(planner.GetMyContextFromRoot(context))
        assert engaged
        entries.append(entry)
    assert entries[0] == pytest.approx(entries[1], abs=1e-9)
    assert 3.0 < entries[0] < 3.5


def test_planner_engages_at_start_when_inside(paper_scenario):
    inside = dataclasses.replace(
        paper_scenario,
        quadrotor_initial_state=dataclasses.replace(
            paper_scenario.quadrotor_initial_state, position_m=[0.6, 0.3, 0.7]
        ),
    )
    diagram = MakeRecoveryDiagram(inside)
    simulator = Simulator(diagram)
    SetInitialConditions(diagram, simulator.get_mutable_context(), inside)
    simulator.get_mutable_context().SetAccuracy(1e-6)
    simulator.Initialize()
    planner = diagram.GetSubsystemByName("ik_planner")
    engaged, entry = planner.engagement(planner.GetMyContextFromRoot(simulator.get_context()))
    assert engaged and entry == 0.0


def test_gravity_compensation_holds_the_arm_still():
    """PD + gravity (eq 11, JointStiffnessController) with q_d = q: no motion."""
    from pydrake.systems.controllers import JointStiffnessController
    from pydrake.systems.primitives import LogVectorOutput

    plant_holder = DiagramBuilder()
    plant = plant_holder.AddSystem(MakeArmPlant())
    controller = plant_holder.AddSystem(
        JointStiffnessController(plant, np.array([20.0, 40, 20]), np.array([6.0, 15, 6]))
    )
    desired = plant_holder.AddSystem(ConstantVectorSource(np.zeros(6)))
    plant_holder.Connect(plant.get_state_output_port(), controller.get_input_port_estimated_state())
    plant_holder.Connect(desired.get_output_port(), controller.get_input_port_desired_state())
    plant_holder.Connect(controller.get_output_port_actuation(), plant.get_actuation_input_port())
    logger = LogVectorOutput(plant.get_state_output_port(), plant_holder)
    diagram = plant_holder.Build()
    rng = np.random.default_rng(11)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 3)
        simulator = Simulator(diagram)
        context = simulator.get_mutable_context()
        plant.SetPositions(plant.GetMyMutableContextFromRoot(context), q)
        desired.get_mutable_source_value(desired.GetMyMutableContextFromRoot(context)).set_value(
            np.concatenate([q, np.zeros(3)])
        )
        simulator.AdvanceTo(2.0)
        log = logger.FindLog(context).data()
        assert np.max(np.abs(log[:3] - q[:, None])) < 1e-9
        assert np.max(np.abs(log[3:])) < 1e-9


def test_exported_inputs_replace_the_constant_sources(diagram, paper_scenario):
    """export_inputs=True: the same dynamics, driven through desired_state and
    external_force; a different target or wind changes them."""
    from recovery_drake.systems.diagrams import EXPORTED_INPUTS, scenario_desired_state

    driven = MakeRecoveryDiagram(paper_scenario, export_inputs=True)
    assert not driven.HasSubsystemNamed("rally_point") and not driven.HasSubsystemNamed("wind")
    names = {driven.get_input_port(i).get_name() for i in range(driven.num_input_ports())}
    assert names == set(EXPORTED_INPUTS)
    context = driven.CreateDefaultContext()
    driven.GetInputPort("desired_state").FixValue(context, scenario_desired_state(paper_scenario))
    expected = diagram.EvalTimeDerivatives(diagram.CreateDefaultContext()).CopyToVector()
    # external_force left unconnected is zero, like the scenario's wind, with
    # the compiled quadrotor (the default, through a ZeroIfUnconnected) ...
    np.testing.assert_allclose(driven.EvalTimeDerivatives(context).CopyToVector(), expected)
    # ... and with the Python one.
    python = MakeRecoveryDiagram(
        dataclasses.replace(paper_scenario, systems="python"), export_inputs=True
    )
    python_context = python.CreateDefaultContext()
    python.GetInputPort("desired_state").FixValue(
        python_context, scenario_desired_state(paper_scenario)
    )
    np.testing.assert_allclose(python.EvalTimeDerivatives(python_context).CopyToVector(), expected)
    quadrotor = driven.GetSubsystemByName("quadrotor")

    def vz_dot():
        quadrotor_context = quadrotor.GetMyContextFromRoot(context)
        return QuadrotorState(quadrotor.EvalTimeDerivatives(quadrotor_context).CopyToVector()).vz

    unforced = vz_dot()
    driven.GetInputPort("external_force").FixValue(context, [0.0, 0.0, -1.64])
    assert vz_dot() == pytest.approx(unforced - 1.0)  # 1.64 N up on 1.64 kg
    assert driven.ToAutoDiffXd().num_input_ports() == 2
