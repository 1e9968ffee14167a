"""The fused build (systems/fused.py) against the readable Python systems.

``systems: fused`` (the default) runs the same equations in fewer systems: its
runs must be the runs of ``systems: python`` to 1e-9 at the same integrator,
with every model on and with every strategy, through the same ports.
"""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.framework import Diagram

from recovery_drake.scenario import LoadScenario
from recovery_drake.systems.diagrams import MakeRecoveryDiagram
from recovery_drake.systems.fused import MakeFusedRecoveryDiagram
from recovery_drake.systems.names import MONITOR, RECOVERY_DIAGRAM
from recovery_drake.systems.simulation import MakeRunDiagram, run_scenario
from recovery_drake.systems.simulator import MakeSimulator, advance
from tests.test_compiled import TOLERANCE, _assert_runs_agree

# Every model on (the realistic scenario: drag, gust, turbulence, carrier climb,
# rotor and joint-motor limits, estimated sensing, the gripper), five ways.
EVERY_MODEL = {
    "realistic": "",
    "seed 2, standard satellite grade": "random_seed: 2\nsensing: {satellite: {grade: standard}}\n",
    "integral controller": "random_seed: 3\nquadrotor_controller: integral\n",
    "moderate turbulence, jacobian rates": (
        "random_seed: 4\nair: {turbulence: {intensity: moderate}}\n"
        "joint_velocity_reference: jacobian\n"
    ),
    "latent satellite, noisy camera": (
        "random_seed: 5\nsensing: {satellite: {latency_s: 0.3}, vision: {sigma_m: 0.02}}\n"
    ),
}


def leaf_count(diagram: Diagram) -> int:
    """The leaf systems a diagram holds, at any depth."""
    return sum(
        leaf_count(system) if isinstance(system, Diagram) else 1 for system in diagram.GetSystems()
    )


def _runs(scenario, backends, **options):
    return [
        run_scenario(dataclasses.replace(scenario, systems=backend), **options)
        for backend in backends
    ]


def _assert_signals_agree(expected, actual):
    for signal in ("estimate", "applied_thrust_and_torques", "grasp_force", "air_velocity"):
        difference = np.abs(expected.signals[signal] - actual.signals[signal]).max()
        assert difference < TOLERANCE, (signal, difference)


# The every-model runs end at 10 s: past the capture, the gust and the climb
# (the suite's time; the fixed step makes each step of them the same anyway),
# logged every 50 ms (each logged instant costs a zero-length step to record
# after its updates; the builds are compared on every row there is).
EVERY_MODEL_DURATION_S = 10.0
EVERY_MODEL_LOG_PERIOD_S = 0.05


@pytest.mark.parametrize("name", sorted(EVERY_MODEL))
def test_with_every_model_on_the_fast_builds_equal_the_python_run(name):
    """At the realistic scenario's fixed step the builds take the same steps:
    the fused runs (and, on the shipped scenario, the compiled one) agree with
    the readable one to 1e-9 until the outcome is decided."""
    scenario = LoadScenario(scenario_name="realistic", data=EVERY_MODEL[name] or None)
    scenario = dataclasses.replace(
        scenario, duration_s=EVERY_MODEL_DURATION_S, log_period_s=EVERY_MODEL_LOG_PERIOD_S
    )
    assert MakeRunDiagram(scenario).HasSubsystemNamed(MONITOR)  # the fused build ran
    backends = ("python", "fused") + (("compiled",) if name == "realistic" else ())
    python, *fast_runs = _runs(scenario, backends, stop_at_capture=True)
    for fast in fast_runs:
        assert fast.outcome == python.outcome
        assert fast.duration_s == python.duration_s
        _assert_runs_agree(python, fast)
        _assert_signals_agree(python, fast)


@pytest.mark.parametrize(
    "data",
    [
        None,
        "arm_planner: predictive\nquadrotor_controller: integral\n",
        "quadrotor_controller: tests.strategy_examples:hover_controller\n",
        "rotors: {model: limited}\narm_motor_model: torque_speed\ngrasp: {model: spring_damper}\n",
    ],
    ids=["paper", "predictive and integral", "a user's controller", "rotors, motors, gripper"],
)
def test_the_fused_paper_run_equals_the_python_run(data):
    """The paper scenario (witness-isolated events, adaptive steps) and its
    strategies: the planner or controller of a strategy is its own system
    in the fused diagram, fed what the traced ones see."""
    scenario = LoadScenario(scenario_name="paper", data=data)
    python, fused = _runs(scenario, ("python", "fused"), stop_at_capture=True)
    assert fused.outcome == python.outcome
    _assert_runs_agree(python, fused)


def test_the_fused_build_holds_fewer_systems_and_the_same_ports():
    realistic = LoadScenario(scenario_name="realistic")
    counts = {}
    for backend in ("python", "compiled", "fused"):
        scenario = dataclasses.replace(realistic, systems=backend)
        counts[backend] = leaf_count(MakeRunDiagram(scenario))
    assert counts["fused"] < counts["python"] < counts["compiled"], counts
    fused = MakeFusedRecoveryDiagram(realistic)
    named = MakeRecoveryDiagram(realistic)
    assert fused.get_name() == named.get_name() == RECOVERY_DIAGRAM
    for count, port in (
        ("num_output_ports", "get_output_port"),
        ("num_input_ports", "get_input_port"),
    ):
        layout = [
            [
                (getattr(d, port)(i).get_name(), getattr(d, port)(i).size())
                for i in range(getattr(d, count)())
            ]
            for d in (fused, named)
        ]
        assert layout[0] == layout[1]


@pytest.mark.parametrize(
    "data",
    [
        None,
        "grasp: {model: spring_damper}\n",
        "carrier_manoeuvres: [{start_s: 1.0, duration_s: 2.0, "
        "peak_acceleration_m_per_s2: [0.5, -0.5, -1.5]}]\n",
    ],
    ids=["paper", "a gripper", "a manoeuvre"],
)
def test_the_fused_diagram_converts_and_evaluates_alike(data):
    scenario = LoadScenario(scenario_name="paper", data=data)
    fused = MakeFusedRecoveryDiagram(scenario)
    python = MakeRecoveryDiagram(dataclasses.replace(scenario, systems="python"))
    expected = python.EvalTimeDerivatives(python.CreateDefaultContext()).CopyToVector()
    actual = fused.EvalTimeDerivatives(fused.CreateDefaultContext()).CopyToVector()
    np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-12)
    symbolic = fused.ToSymbolic()
    assert symbolic.num_output_ports() == fused.num_output_ports()
    autodiff = fused.ToAutoDiffXd()
    derivatives = autodiff.EvalTimeDerivatives(autodiff.CreateDefaultContext()).CopyToVector()
    np.testing.assert_allclose([d.value() for d in derivatives], expected, rtol=0, atol=1e-12)


def test_one_fused_diagram_runs_two_starts_as_two_diagrams(paper_scenario):
    """A sweep reuses one diagram with a fresh context per sample
    (SetInitialConditions sets the monitor's latches and the rotors'
    thrusts): the second run is the first, bit for bit."""
    scenario = LoadScenario(
        scenario_name="paper", data="rotors: {model: limited}\ngrasp: {model: spring_damper}\n"
    )
    diagram = MakeFusedRecoveryDiagram(scenario)
    simulator = MakeSimulator(diagram, scenario)
    advance(simulator, 6.0)
    first = simulator.get_context().get_continuous_state_vector().CopyToVector()
    assert diagram.GetOutputPort("capture").Eval(simulator.get_context())[0] == 1.0
    again = MakeSimulator(diagram, scenario)
    assert diagram.GetOutputPort("capture").Eval(again.get_context())[0] == 0.0
    advance(again, 6.0)
    np.testing.assert_array_equal(
        again.get_context().get_continuous_state_vector().CopyToVector(), first
    )


def test_a_fused_run_is_drawn_as_its_named_systems(paper_run):
    """simulate's diagram.svg shows the paper's parts, not the fused build's."""
    from recovery_drake.report.files import block_diagram, graphviz_string
    from recovery_drake.systems.names import CASCADE_CONTROLLER, IK_PLANNER

    assert paper_run.diagram.GetSubsystemByName(RECOVERY_DIAGRAM).HasSubsystemNamed(MONITOR)
    drawn = block_diagram(paper_run)
    assert drawn.HasSubsystemNamed(CASCADE_CONTROLLER) and drawn.HasSubsystemNamed(IK_PLANNER)
    dot = graphviz_string(drawn)
    assert f"name={CASCADE_CONTROLLER}" in dot and f"name={MONITOR}\n" not in dot
    assert "name=quadrotor_dynamics" not in dot
