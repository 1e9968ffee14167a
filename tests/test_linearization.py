"""Operating points, linearisations and the symbolic form (analysis/operating_point.py,
analysis/linear_models.py, analysis/linearize.py, analysis/symbolic.py)."""

import dataclasses

import numpy as np
import pydrake.math as drake_math
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import LeafSystem, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.analysis import linear_models
from recovery_drake.analysis.linearize import AnalysisError, linearize
from recovery_drake.analysis.operating_point import (
    DESIRED_JOINT_STATE,
    MakeArmClosedLoop,
    arm_equilibrium,
    find_quadrotor_equilibrium,
)
from recovery_drake.analysis.symbolic import (
    formula_text,
    simplify,
    symbolic_hover_linearization,
)
from recovery_drake.scenario import QuadrotorParameters
from recovery_drake.systems.diagrams import MakeQuadrotorControlDiagram, MakeRecoveryDiagram
from recovery_drake.systems.names import ARM_PLANT, IK_PLANNER, PD_GRAVITY_CONTROLLER, QUADROTOR
from recovery_drake.systems.simulation import run_scenario

# A mild wind that the quadrotor can hold against inside the arm's reach.
MILD_WIND_N = [0.3, -0.2, 0.5]


@pytest.fixture(scope="module")
def quadrotor_point(paper_scenario):
    return find_quadrotor_equilibrium(paper_scenario)


@pytest.fixture(scope="module")
def arm_point(paper_scenario, quadrotor_point):
    return arm_equilibrium(paper_scenario, quadrotor_point.position)


def _central_difference_jacobian(function, x, step=1e-6):
    columns = []
    for j in range(len(x)):
        offset = np.zeros(len(x))
        offset[j] = step
        columns.append((function(x + offset) - function(x - offset)) / (2 * step))
    return np.column_stack(columns)


def _match_eigenvalues(expected, actual, tolerance):
    """Greedy one-to-one matching; returns the largest mismatch relative to max(1, |lambda|)."""
    remaining = list(actual)
    worst = 0.0
    for value in expected:
        distances = [abs(value - other) for other in remaining]
        k = int(np.argmin(distances))
        worst = max(worst, distances[k] / max(1.0, abs(value)))
        remaining.pop(k)
    assert worst < tolerance, worst
    return worst


# ---- operating point --------------------------------------------------------


def test_paper_hover_is_the_rally_point_with_thrust_mg(paper_scenario, quadrotor_point):
    mass = paper_scenario.quadrotor.mass_kg
    np.testing.assert_allclose(quadrotor_point.position, paper_scenario.rally_point_m, atol=1e-12)
    np.testing.assert_allclose(quadrotor_point.state[[0, 1, 2, 3, 4, 5, 9, 10, 11]], 0, atol=1e-12)
    np.testing.assert_allclose(quadrotor_point.thrust_and_torques, [mass * 9.81, 0, 0, 0])


def test_arm_equilibrium_puts_the_tip_on_the_hover_point(paper_scenario, quadrotor_point):
    from recovery_drake.systems.arm_plant import MakeArmPlant

    point = arm_equilibrium(paper_scenario, quadrotor_point.position)
    plant = MakeArmPlant(paper_scenario.arm_mount.GetDeterministicValue())
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, point.positions)
    tip = plant.GetFrameByName("tip").CalcPoseInWorld(context).translation()
    from recovery_drake.model.frames import p_WQ_from_p_NQ

    np.testing.assert_allclose(tip, p_WQ_from_p_NQ(quadrotor_point.position), atol=1e-12)
    # The torque there is the gravity compensation: it cancels the plant's gravity.
    np.testing.assert_allclose(
        point.torques, -plant.CalcGravityGeneralizedForces(context), atol=1e-12
    )


def test_windy_hover_is_where_a_run_converges(paper_scenario):
    """With wind and no integral action the hover is offset; a simulation ends there."""
    windy = dataclasses.replace(paper_scenario, wind_force_N=MILD_WIND_N, duration_s=20.0)
    point = find_quadrotor_equilibrium(windy)
    assert np.linalg.norm(point.offset_from_rally_point()) > 0.05
    assert abs(point.state[1]) > 1e-3  # tilted into the wind
    result = run_scenario(windy)
    np.testing.assert_allclose(result.quadrotor_state[-1], point.state, atol=1e-5)
    # The closed loop linearised there is stable (Linearize's own equilibrium check passes).
    closed = linear_models.quadrotor_closed_loop(windy, point)
    assert np.max(closed.eigenvalues().real) < 0


# ---- open loop and symbolic ---------------------------------------------------


@pytest.mark.parametrize("model", ["as_printed", "rigid_body"])
def test_symbolic_formulas_match_linearize(paper_scenario, model):
    scenario = dataclasses.replace(paper_scenario, horizontal_model=model)
    symbolic = symbolic_hover_linearization(scenario)
    rng = np.random.default_rng(7)
    for _ in range(3):
        mass, Ixx, Iyy, Izz = rng.uniform(0.5, 3.0), *rng.uniform(0.01, 0.2, size=3)
        parameters = QuadrotorParameters(mass_kg=mass, Ixx_kg_m2=Ixx, Iyy_kg_m2=Iyy, Izz_kg_m2=Izz)
        varied = dataclasses.replace(scenario, quadrotor=parameters)
        numeric = linear_models.quadrotor_open_loop(varied, find_quadrotor_equilibrium(varied))
        A, B = symbolic.evaluate(
            {"mass": mass, "Ixx": Ixx, "Iyy": Iyy, "Izz": Izz, "Jr": 9e-5, "gravity": 9.81}
        )
        np.testing.assert_allclose(A, numeric.A, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(B, numeric.B, rtol=1e-12, atol=1e-12)
    printed = {f"{m}[{r}, {c}] = {text}" for m, r, c, text in symbolic.nonzero_entries()}
    sign = "" if model == "as_printed" else "-"
    other = "-" if model == "as_printed" else ""
    assert {
        f"A[vx, theta] = {sign}g",
        f"A[vy, phi] = {other}g",
        "B[vz, F] = -1/m",
        "B[p, tau_x] = 1/Ixx",
        "B[r, tau_z] = 1/Izz",
    } <= printed
    assert len(printed) == 12  # six integrator links, two tilt terms, four inputs


def test_formula_text():
    from pydrake.symbolic import Variable

    m, g, I = Variable("m"), Variable("g"), Variable("Ixx")
    assert formula_text(simplify(-(m * g) / m**2)) == "-g/m"
    assert formula_text(simplify(2 * g * m**2 / I)) == "2 m^2 g/Ixx"
    assert formula_text(simplify(I / I**2)) == "1/Ixx"


# ---- closed loops -----------------------------------------------------------


def test_closed_loop_is_plant_plus_controller(paper_scenario, quadrotor_point, arm_point):
    open_loop = linear_models.quadrotor_open_loop(paper_scenario, quadrotor_point)
    D = linear_models.cascade_controller_jacobian(paper_scenario, quadrotor_point)
    closed = linear_models.quadrotor_closed_loop(paper_scenario, quadrotor_point)
    np.testing.assert_allclose(closed.A, open_loop.A + open_loop.B @ D, atol=1e-12)
    arm_open = linear_models.arm_open_loop(paper_scenario, arm_point)
    arm_D = linear_models.arm_controller_jacobian(paper_scenario, arm_point)
    arm_closed = linear_models.arm_closed_loop(paper_scenario, arm_point)
    np.testing.assert_allclose(arm_closed.A, arm_open.A + arm_open.B @ arm_D, atol=1e-9)


def test_arm_closed_loop_is_the_systems_layer_eq_11(paper_scenario, arm_point):
    """MakeArmClosedLoop wires eq (11) with AddPdGravityController: its controller
    is the recovery diagram's, and holds the tip at rest on the hover point."""
    diagram = MakeArmClosedLoop(paper_scenario, arm_point.positions)
    for name in (ARM_PLANT, PD_GRAVITY_CONTROLLER, DESIRED_JOINT_STATE):
        assert diagram.HasSubsystemNamed(name), name
    assert diagram.num_input_ports() == 0 and diagram.num_output_ports() == 0
    context = diagram.CreateDefaultContext()
    plant = diagram.GetSubsystemByName(ARM_PLANT)
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), arm_point.positions)
    np.testing.assert_allclose(diagram.EvalTimeDerivatives(context).CopyToVector(), 0, atol=1e-9)
    controller = diagram.GetSubsystemByName(PD_GRAVITY_CONTROLLER)
    torque = controller.get_output_port_actuation().Eval(controller.GetMyContextFromRoot(context))
    np.testing.assert_allclose(torque, arm_point.torques, atol=1e-12)


def test_linearize_agrees_with_finite_differences(paper_scenario, quadrotor_point, arm_point):
    diagram = MakeQuadrotorControlDiagram(paper_scenario)
    context = diagram.CreateDefaultContext()

    def xdot(x):
        context.SetContinuousState(x)
        return diagram.EvalTimeDerivatives(context).CopyToVector()

    closed = linear_models.quadrotor_closed_loop(paper_scenario, quadrotor_point)
    finite = _central_difference_jacobian(xdot, quadrotor_point.state)
    np.testing.assert_allclose(closed.A, finite, rtol=1e-6, atol=1e-6)

    arm_diagram = MakeArmClosedLoop(paper_scenario, arm_point.positions)
    arm_context = arm_diagram.CreateDefaultContext()

    def arm_xdot(x):
        arm_context.SetContinuousState(x)
        return arm_diagram.EvalTimeDerivatives(arm_context).CopyToVector()

    arm_closed = linear_models.arm_closed_loop(paper_scenario, arm_point)
    arm_finite = _central_difference_jacobian(arm_xdot, np.r_[arm_point.positions, np.zeros(3)])
    np.testing.assert_allclose(arm_closed.A, arm_finite, rtol=1e-6, atol=1e-6)


def test_eigenvalues_are_stable_and_those_of_the_recovery_diagram(
    paper_scenario, quadrotor_point, arm_point
):
    """The whole recovery diagram, differenced at the capture equilibrium, has the
    quadrotor's and the arm's closed-loop eigenvalues (it is block triangular)."""
    quad = linear_models.quadrotor_closed_loop(paper_scenario, quadrotor_point).eigenvalues()
    arm = linear_models.arm_closed_loop(paper_scenario, arm_point).eigenvalues()
    assert np.max(quad.real) < 0 and np.max(arm.real) < 0

    diagram = MakeRecoveryDiagram(paper_scenario)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    quadrotor = diagram.GetSubsystemByName(QUADROTOR)
    quadrotor.GetMyMutableContextFromRoot(context).SetContinuousState(quadrotor_point.state)
    plant = diagram.GetSubsystemByName(ARM_PLANT)
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), arm_point.positions)
    simulator.Initialize()  # the planner engages: the quadrotor is inside the reach
    planner = diagram.GetSubsystemByName(IK_PLANNER)
    assert planner.engagement(planner.GetMyContextFromRoot(context))[0]
    x0 = context.get_continuous_state_vector().CopyToVector()

    def xdot(x):
        context.SetContinuousState(x)
        return diagram.EvalTimeDerivatives(context).CopyToVector()

    assert np.max(np.abs(xdot(x0))) < 1e-9
    finite = np.linalg.eigvals(_central_difference_jacobian(xdot, x0))
    _match_eigenvalues(np.concatenate([quad, arm]), finite, 1e-6)


# ---- bad input --------------------------------------------------------------


@pytest.mark.parametrize(
    "wind, expected",
    [
        ([0.0, 0.0, -20.0], "lifts more than the weight"),
        ([200.0, 0.0, 0.0], "past the thrust guard"),
    ],
)
def test_wind_that_leaves_no_hover(paper_scenario, wind, expected):
    windy = dataclasses.replace(paper_scenario, wind_force_N=wind)
    with pytest.raises(AnalysisError, match=expected) as error:
        find_quadrotor_equilibrium(windy)
    assert "leaves no hover" in str(error.value) and "\n" not in str(error.value)


def test_wind_against_no_horizontal_gain_has_no_equilibrium(paper_scenario):
    gains = dataclasses.replace(paper_scenario.cascade_gains, K_xy=[0.0, 0.0])
    windy = dataclasses.replace(paper_scenario, wind_force_N=[1.0, 0.0, 0.0], cascade_gains=gains)
    with pytest.raises(AnalysisError, match="no isolated equilibrium"):
        find_quadrotor_equilibrium(windy)


def test_hover_out_of_reach_is_no_arm_equilibrium(paper_scenario):
    with pytest.raises(AnalysisError, match="outside the reach"):
        arm_equilibrium(paper_scenario, [3.0, 0.0, 0.5])


def test_off_equilibrium_point_is_refused(paper_scenario, quadrotor_point):
    moved = dataclasses.replace(quadrotor_point, state=quadrotor_point.state + 0.1)
    with pytest.raises(AnalysisError, match="not an equilibrium"):
        linear_models.quadrotor_closed_loop(paper_scenario, moved)


class _FloatOnly(LeafSystem):
    """A system without scalar conversion: it cannot be linearised."""

    def __init__(self):
        super().__init__()
        self.DeclareContinuousState(1)

    def DoCalcTimeDerivatives(self, context, derivatives):
        derivatives.get_mutable_vector().SetFromVector([0.0])


def test_system_without_autodiff_cannot_be_linearised():
    system = _FloatOnly()
    with pytest.raises(AnalysisError, match="cannot linearise the test system") as error:
        linearize(system, system.CreateDefaultContext(), what="the test system")
    assert "\n" not in str(error.value)


@TemplateSystem.define("_SquareRoot_")
def _SquareRoot_(T):
    class Impl(LeafSystem_[T]):
        """xdot = sqrt(x): an equilibrium at 0 where the Jacobian is infinite."""

        def _construct(self, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self.DeclareContinuousState(1)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, converter=converter)

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().GetAtIndex(0)
            derivatives.get_mutable_vector().SetFromVector([drake_math.sqrt(x)])

    return Impl


def test_non_differentiable_point_cannot_be_linearised():
    system = _SquareRoot_[None]()
    context = system.CreateDefaultContext()
    with pytest.raises(AnalysisError, match="Jacobian A is not finite"):
        linearize(system, context, what="sqrt")
