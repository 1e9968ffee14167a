"""The compiled backend (systems/compiled.py) against the readable Python systems.

``systems: compiled`` must give the run of ``systems: python``: the same
trajectory to 1e-9 m over the whole run, the same witness-isolated events,
the same accessors, and diagrams that convert and linearise alike.
"""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.common.schema import Transform
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Linearize

from recovery_drake.model.state import POSITION, QuadrotorState
from recovery_drake.scenario import LoadScenario
from recovery_drake.systems.compiled import (
    CompiledCascadeController,
    CompiledQuadrotor,
)
from recovery_drake.systems.diagrams import (
    SYSTEM_CLASSES,
    MakeQuadrotorControlDiagram,
    MakeRecoveryDiagram,
    scenario_desired_state,
)
from recovery_drake.systems.divergence import SimulationDiverged
from recovery_drake.systems.names import (
    CAPTURE_MONITOR,
    CASCADE_CONTROLLER,
    IK_PLANNER,
    QUADROTOR,
)
from recovery_drake.systems.simulation import MakeRunDiagram, run_scenario
from recovery_drake.systems.simulator import MakeSimulator, advance

# The bound the issue sets on the two backends' difference (m, and s for events).
TOLERANCE = 1e-9


def _both(scenario, duration_s=None):
    return [
        run_scenario(dataclasses.replace(scenario, systems=backend), duration_s)
        for backend in ("python", "compiled")
    ]


def _other_scenario():
    """Every branch the paper run does not take: the rigid-body signs, the
    Jacobian rate reference, the negative elbow, a tilted and offset mount,
    a non-zero hold, a wind and another start."""
    return LoadScenario(
        scenario_name="paper",
        data="""
horizontal_model: rigid_body
joint_velocity_reference: jacobian
elbow_branch: negative
arm_mount:
  translation: [0.1, -0.1, 0.05]
  rotation: !Rpy { deg: [4.0, -3.0, 10.0] }
arm_initial_positions_rad: [0.2, -0.3, -0.4]
wind_force_N: [0.3, -0.2, 0.1]
quadrotor_initial_state:
  euler_angles_rad: [-0.2, 0.3, 0.4]
  body_rates_rad_per_s: [0.1, -0.1, 0.2]
  position_m: [1.9, -1.2, 2.4]
  velocity_m_per_s: [0.2, 0.1, -0.1]
rally_point_m: [0.4, -0.5, 0.6]
""",
    )


# A quadrotor that enters the reach fast and leaves it again, so the IK's target
# sits on the reach's edge (full stretch) after entry, where the acos of
# Appendix 3 amplifies any rounding: the hostile case for equality.
_LEAVES_REACH = """
rally_point_m: [0.5, 0.5, 0.5]
quadrotor_initial_state:
  position_m: [0.4, 0.3, 0.7]
  velocity_m_per_s: [6.0, 0.0, 0.0]
"""
# Starting exactly on the edge of the reach, the arm at full stretch.
_ON_THE_EDGE = """
quadrotor_initial_state:
  position_m: [1.0, 0.0, 0.5]
"""


def _scenario(which, paper_scenario):
    if which == "paper":
        return paper_scenario, None
    if which == "other":
        return _other_scenario(), 9.0
    data = {"leaves_reach": _LEAVES_REACH, "on_the_edge": _ON_THE_EDGE}[which.split("+")[0]]
    if which.endswith("+jacobian"):
        data += "joint_velocity_reference: jacobian\n"
    return LoadScenario(scenario_name="paper", data=data), 5.0


# The joint angles, rates and torques of a run whose damped Jacobian acts at
# full stretch: there (J J^T + lambda^2 I) has a condition number near 1e4 and
# turns the two backends' rounding (1e-16) into 2e-12 rad/s per evaluation, to
# which the adaptive step control reacts with other steps: 5e-8 rad in 5 s,
# while the positions stay within 1e-9 m (the tip is insensitive to q3 at full
# stretch).  At a fixed step the same run agrees to 1e-12
# (test_damped_jacobian_at_full_stretch_agrees_at_a_fixed_step).
_SINGULAR_ANGLE_TOLERANCE = {"arm_state": 1e-6, "joint_torque": 1e-5}


def _assert_runs_agree(python, compiled, singular=False):
    assert compiled.times.shape == python.times.shape
    np.testing.assert_array_equal(compiled.times, python.times)
    # The positions, in m: the quadrotor's centre of mass and the arm's tip.
    for field, columns in (("quadrotor_state", POSITION), ("tip_position", slice(None))):
        difference = np.abs(getattr(compiled, field) - getattr(python, field))[:, columns].max()
        assert difference < TOLERANCE, (field, difference)
    # Every logged column: angles in rad, rates, torques in N m.
    for field in ("quadrotor_state", "arm_state", "joint_torque"):
        bound = _SINGULAR_ANGLE_TOLERANCE.get(field, TOLERANCE) if singular else TOLERANCE
        difference = np.abs(getattr(compiled, field) - getattr(python, field)).max()
        assert difference < bound, (field, difference)
    for event in ("scope_entry_time_s", "capture_time_s"):
        a, b = getattr(python, event), getattr(compiled, event)
        assert (math.isnan(a) and math.isnan(b)) or abs(a - b) < TOLERANCE, (event, a, b)


@pytest.mark.parametrize(
    "which",
    ["paper", "other", "leaves_reach", "leaves_reach+jacobian", "on_the_edge+jacobian"],
)
def test_compiled_run_equals_the_python_run(paper_scenario, which):
    scenario, duration = _scenario(which, paper_scenario)
    python, compiled = _both(scenario, duration)
    if which in ("paper", "other"):
        assert np.isfinite(python.scope_entry_time_s) and np.isfinite(python.capture_time_s)
    _assert_runs_agree(python, compiled, singular=which.endswith("+jacobian"))


def test_damped_jacobian_at_full_stretch_agrees_at_a_fixed_step():
    scenario = LoadScenario(
        scenario_name="paper",
        data=_LEAVES_REACH
        + "joint_velocity_reference: jacobian\n"
        + "simulator_config: {integration_scheme: runge_kutta3, max_step_size: 0.002, "
        + "use_error_control: false, accuracy: 1.0e-5}\n",
    )
    _assert_runs_agree(*_both(scenario, 5.0))


def test_compiled_named_systems_swap_every_hot_path_system(paper_scenario):
    """The default (fused) backend's named diagram is the compiled one."""
    assert paper_scenario.systems == "fused"
    diagram = MakeRecoveryDiagram(paper_scenario)
    python = MakeRecoveryDiagram(dataclasses.replace(paper_scenario, systems="python"))
    # The paper's diagram holds the four hot-path systems (the air model is off).
    for name in (QUADROTOR, CASCADE_CONTROLLER, IK_PLANNER, CAPTURE_MONITOR):
        assert isinstance(diagram.GetSubsystemByName(name), SYSTEM_CLASSES["compiled"][name])
        assert isinstance(python.GetSubsystemByName(name), SYSTEM_CLASSES["python"][name])
    # The same exported ports, by name and size.
    for a, b in ((diagram, python),):
        for get, count in (
            (lambda d, i: d.get_input_port(i), "num_input_ports"),
            (lambda d, i: d.get_output_port(i), "num_output_ports"),
        ):
            assert getattr(a, count)() == getattr(b, count)()
            for i in range(getattr(a, count)()):
                assert get(a, i).get_name() == get(b, i).get_name()
                assert get(a, i).size() == get(b, i).size()


def _port_layout(system, count: str, port: str):
    """[(name, size)] of a system's input or output ports, in index order."""
    ports = [getattr(system, port)(i) for i in range(getattr(system, count)())]
    return [(p.get_name(), p.size()) for p in ports]


@pytest.mark.parametrize("name", sorted(SYSTEM_CLASSES["python"]))
def test_each_compiled_system_has_the_python_systems_ports_in_order(name):
    python, compiled = SYSTEM_CLASSES["python"][name](), SYSTEM_CLASSES["compiled"][name]()
    for count, port in (
        ("num_input_ports", "get_input_port"),
        ("num_output_ports", "get_output_port"),
    ):
        assert _port_layout(compiled, count, port) == _port_layout(python, count, port)


def test_set_gains_changes_the_compiled_controller_as_the_python_one(paper_scenario):
    thrusts = {}
    for backend in ("python", "compiled"):
        scenario = dataclasses.replace(paper_scenario, systems=backend)
        diagram = MakeQuadrotorControlDiagram(scenario)
        controller = diagram.GetSubsystemByName(CASCADE_CONTROLLER)
        context = diagram.CreateDefaultContext()
        controller_context = controller.GetMyMutableContextFromRoot(context)
        controller.SetGains(controller_context, "K_z", [6.0, 1.5])
        controller.SetAssumedMass(controller_context, 2.0)
        assert controller.get_parameters(controller_context).K_z_p == 6.0
        assert controller.get_parameters(controller_context).mass == 2.0
        thrusts[backend] = diagram.GetOutputPort("thrust_and_torques").Eval(context)
    np.testing.assert_allclose(thrusts["compiled"], thrusts["python"], rtol=0, atol=1e-12)
    # And the change is real: the default gains give another thrust.
    default = MakeQuadrotorControlDiagram(paper_scenario)
    assert not np.allclose(
        default.GetOutputPort("thrust_and_torques").Eval(default.CreateDefaultContext()),
        thrusts["compiled"],
    )


def test_compiled_quadrotor_parameters_live_in_the_context(paper_scenario):
    diagram = MakeQuadrotorControlDiagram(paper_scenario)
    quadrotor = diagram.GetSubsystemByName(QUADROTOR)
    context = diagram.CreateDefaultContext()
    quadrotor_context = quadrotor.GetMyMutableContextFromRoot(context)
    before = diagram.EvalTimeDerivatives(context).CopyToVector()
    quadrotor.get_mutable_parameter_vector(quadrotor_context).SetAtIndex(0, 3.28)  # mass
    after = diagram.EvalTimeDerivatives(context).CopyToVector()
    # Doubling the mass halves the thrust's acceleration F/m.
    g = 9.81
    assert after[11] - g == pytest.approx((before[11] - g) / 2, rel=1e-9)
    # A new default Context starts at the scenario's initial state, not at 0.
    np.testing.assert_array_equal(
        diagram.CreateDefaultContext().get_continuous_state_vector().CopyToVector(),
        paper_scenario.quadrotor_initial_state.to_vector(),
    )


def _hover_linearization(scenario):
    diagram = MakeQuadrotorControlDiagram(scenario)
    context = diagram.CreateDefaultContext()
    hover = np.zeros(12)
    hover[6:9] = scenario.rally_point_m
    context.SetContinuousState(hover)
    return Linearize(diagram, context)


def test_compiled_loop_linearises_as_the_python_loop(paper_scenario):
    python = _hover_linearization(dataclasses.replace(paper_scenario, systems="python"))
    compiled = _hover_linearization(paper_scenario)
    assert np.isfinite(compiled.A()).all()
    np.testing.assert_allclose(compiled.A(), python.A(), rtol=0, atol=1e-9)
    # The attitude poles of the paper's gains (-101.7, -160.7) are in it.
    assert np.min(np.linalg.eigvals(compiled.A()).real) == pytest.approx(-160.68, abs=0.01)


def test_compiled_recovery_diagram_converts_and_evaluates_alike(paper_scenario):
    diagram = MakeRecoveryDiagram(paper_scenario)
    python = MakeRecoveryDiagram(dataclasses.replace(paper_scenario, systems="python"))
    for scalar in ("ToAutoDiffXd", "ToSymbolic"):
        converted = getattr(diagram, scalar)()
        assert converted.num_output_ports() == diagram.num_output_ports()
    autodiff = diagram.ToAutoDiffXd()
    context = autodiff.CreateDefaultContext()
    derivatives = autodiff.EvalTimeDerivatives(context).CopyToVector()
    expected = python.EvalTimeDerivatives(python.CreateDefaultContext()).CopyToVector()
    np.testing.assert_allclose([d.value() for d in derivatives], expected, rtol=0, atol=1e-12)


def test_compiled_planner_engages_from_the_witness_state(paper_scenario):
    """Inside the reach at the start: the initialization event engages both."""
    inside = dataclasses.replace(
        paper_scenario,
        quadrotor_initial_state=dataclasses.replace(
            paper_scenario.quadrotor_initial_state, position_m=[0.4, 0.3, 0.7]
        ),
    )
    desired = {}
    for backend in ("python", "compiled"):
        scenario = dataclasses.replace(inside, systems=backend)
        result = run_scenario(scenario, 0.05)
        assert result.scope_entry_time_s == 0.0
        diagram = result.diagram.GetSubsystemByName("recovery_system")
        assert diagram.GetSubsystemByName(IK_PLANNER).kinematics.reach == 1.0
        desired[backend] = result.arm_state[-1]
    np.testing.assert_allclose(desired["compiled"], desired["python"], rtol=0, atol=TOLERANCE)


def test_compiled_external_force_must_be_connected():
    builder = DiagramBuilder()
    quadrotor = builder.AddSystem(CompiledQuadrotor())
    controller = builder.AddSystem(CompiledCascadeController())
    builder.Connect(quadrotor.get_state_output_port(), controller.get_quadrotor_state_input_port())
    builder.Connect(
        controller.get_thrust_and_torques_output_port(),
        quadrotor.get_thrust_and_torques_input_port(),
    )
    builder.ExportInput(controller.get_desired_state_input_port(), "desired_state")
    builder.ExportInput(quadrotor.get_external_force_input_port(), "external_force")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    diagram.get_input_port(0).FixValue(context, scenario_desired_state(LoadScenario()))
    with pytest.raises(RuntimeError, match="CompiledQuadrotor.*inputs.* is not connected"):
        diagram.EvalTimeDerivatives(context)
    diagram.get_input_port(1).FixValue(context, np.zeros(3))
    assert np.isfinite(diagram.EvalTimeDerivatives(context).CopyToVector()).all()


def test_mount_rotation_reaches_the_compiled_kinematics():
    """A guard against a compiled system built with a default mount."""
    scenario = LoadScenario(scenario_name="paper")
    tilted = dataclasses.replace(
        scenario, arm_mount=Transform(RigidTransform(RollPitchYaw(0.0, 0.0, 0.5), [0.0, 0.0, 0.0]))
    )
    tips = []
    for s in (scenario, tilted):
        diagram = MakeRecoveryDiagram(s)
        context = diagram.CreateDefaultContext()
        context.get_mutable_continuous_state_vector().SetAtIndex(0, 0.3)  # q1
        tips.append(diagram.GetOutputPort("tip_position").Eval(context))
    assert np.abs(tips[0] - tips[1]).max() > 0.1


@pytest.mark.parametrize("backend", ["python", "compiled", "fused"])
def test_a_nan_state_is_named_by_every_backend(paper_scenario, backend):
    """A NaN reaches the compiled (and fused) systems' expressions (Drake's
    symbolic sqrt refuses it with a ValueError) before the monitor: advance
    names it alike.  The fused backend's diagram is the run's (MakeRunDiagram)."""
    scenario = dataclasses.replace(paper_scenario, systems=backend)
    diagram = MakeRunDiagram(scenario)
    simulator = MakeSimulator(diagram, scenario)
    advance(simulator, 1.0)
    quadrotor = diagram.GetSubsystemByName(QUADROTOR)
    state = quadrotor.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    x = state.get_continuous_state_vector().CopyToVector()
    x[QuadrotorState.get_fields().index("z")] = np.nan
    state.SetContinuousState(x)
    with pytest.raises(SimulationDiverged, match=r"^quadrotor z = nan at t = 1\.0000 s$"):
        advance(simulator, 1.5)
