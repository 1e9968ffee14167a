"""Every integration scheme a scenario accepts gives the right answer.

Each is run on the paper scenario's first 6 s (scope entry and capture
included) with the shipped accuracy and step, and compared with a tight
reference (runge_kutta5 at accuracy 1e-9) over every logged sample.  The
bounds are each scheme's order at the shipped step: first-order schemes
without error control (explicit, semi-explicit Euler) take fixed 0.01 s steps,
first-order implicit ones have error control at accuracy 1e-5.

velocity_implicit_euler once gave a 9 m error here: Drake's integrator reads
the first entries of the whole continuous state as the arm's positions, which
holds only if the diagram's state is laid out [q, v, z]; MakeRecoveryDiagram
adds the plant first, and MakeSimulator refuses a diagram laid out otherwise.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Integrator

from recovery_drake import LoadScenario, MakeRecoveryDiagram, MakeSimulator, ScenarioError
from recovery_drake.model.state import JOINT_ANGLES, POSITION
from recovery_drake.scenario import accepted_integration_schemes
from recovery_drake.scenario.validation import FIXED_STEP_SCHEMES
from recovery_drake.systems.simulation import run_scenario

DURATION_S = 6.0
# The largest position error (m) or joint-angle error (rad) each scheme may have.
BOUND = {
    "explicit_euler": 0.06,
    "semi_explicit_euler": 0.06,
    "implicit_euler": 0.01,
    "radau1": 0.01,
    "velocity_implicit_euler": 0.01,
    "runge_kutta2": 0.002,
}
HIGHER_ORDER_BOUND = 1e-4


def _run(scheme: str, accuracy: float = 1e-5):
    # A scheme without an error estimate steps at max_step_size, the paper's
    # 0.01 s (refused with use_error_control on).
    fixed = ", use_error_control: false" if scheme in FIXED_STEP_SCHEMES else ""
    return run_scenario(
        LoadScenario(
            scenario_name="paper",
            data=f"duration_s: {DURATION_S}\nsimulator_config: "
            f"{{integration_scheme: {scheme}, accuracy: {accuracy!r}{fixed}}}",
        )
    )


def test_the_fixed_step_schemes_are_drakes_without_error_control():
    builder = DiagramBuilder()
    state = builder.AddSystem(Integrator(1))
    one = builder.AddSystem(ConstantVectorSource(np.ones(1)))
    builder.Connect(one.get_output_port(), state.get_input_port())
    diagram = builder.Build()
    fixed = []
    for scheme in accepted_integration_schemes():
        simulator = Simulator(diagram)
        ApplySimulatorConfig(
            SimulatorConfig(integration_scheme=scheme, use_error_control=True), simulator
        )
        if simulator.get_integrator().get_fixed_step_mode():
            fixed.append(scheme)
    assert sorted(fixed) == sorted(FIXED_STEP_SCHEMES)


@pytest.mark.parametrize("scheme", FIXED_STEP_SCHEMES)
def test_a_fixed_step_scheme_with_error_control_is_refused(scheme):
    with pytest.raises(ScenarioError, match=f"{scheme} has no error estimate"):
        LoadScenario(
            scenario_name="paper",
            data=f"simulator_config: {{integration_scheme: {scheme}, accuracy: 1.0e-9}}",
        )


@pytest.fixture(scope="module")
def reference():
    return _run("runge_kutta5", accuracy=1e-9)


def _error(run, reference) -> float:
    return max(
        np.abs(run.quadrotor_state[:, POSITION] - reference.quadrotor_state[:, POSITION]).max(),
        np.abs(run.arm_state[:, JOINT_ANGLES] - reference.arm_state[:, JOINT_ANGLES]).max(),
    )


def test_every_drake_scheme_but_cenic_is_accepted():
    assert "velocity_implicit_euler" in accepted_integration_schemes()
    assert "cenic" not in accepted_integration_schemes()
    assert set(accepted_integration_schemes()) <= set(BOUND) | {
        "bogacki_shampine3",
        "radau3",
        "runge_kutta3",
        "runge_kutta5",
    }


@pytest.mark.parametrize("scheme", accepted_integration_schemes())
def test_scheme_agrees_with_the_tight_reference(scheme, reference):
    run = _run(scheme)
    assert _error(run, reference) < BOUND.get(scheme, HIGHER_ORDER_BOUND)
    assert abs(run.capture_time_s - reference.capture_time_s) < 0.05


def test_velocity_implicit_euler_converges_as_the_accuracy_tightens(reference):
    loose = _error(_run("velocity_implicit_euler", 1e-4), reference)
    tight = _error(_run("velocity_implicit_euler", 1e-6), reference)
    assert tight < loose / 5


def test_velocity_implicit_euler_refuses_a_diagram_not_laid_out_q_v_z(paper_scenario):
    scenario = LoadScenario(
        scenario_name="paper",
        data="simulator_config: {integration_scheme: velocity_implicit_euler}",
    )
    builder = DiagramBuilder()
    extra = builder.AddSystem(Integrator(1))  # state z added before the plant's q, v
    one = builder.AddSystem(ConstantVectorSource(np.ones(1)))
    builder.Connect(one.get_output_port(), extra.get_input_port())
    builder.AddSystem(MakeRecoveryDiagram(scenario))
    with pytest.raises(ScenarioError, match=r"laid out \[q, v, z\]"):
        MakeSimulator(builder.Build(), scenario)
