"""A user's own strategies, named in scenarios as ``tests.strategy_examples:...``."""

import numpy as np
from pydrake.systems.framework import LeafSystem

from recovery_drake.systems.ik_planner import IkPlanner


def paper_planner_of(scenario, plant):
    """The paper's planner built by a user: a factory returning a new System."""
    return IkPlanner(
        X_NA=scenario.arm_mount.GetDeterministicValue(),
        hold_positions=scenario.arm_initial_positions_rad,
    )


class _HoverThrust(LeafSystem):
    """A controller that commands hover thrust and no torque (for the port check)."""

    def __init__(self, scenario, with_desired_input=True):
        LeafSystem.__init__(self)
        self._thrust = scenario.quadrotor.mass_kg * 9.81
        self.DeclareVectorInputPort("quadrotor_state", 12)
        if with_desired_input:
            self.DeclareVectorInputPort("desired_state", 6)
        self.DeclareVectorOutputPort("thrust_and_torques", 4, self._calc)

    def _calc(self, context, output):
        output.SetFromVector(np.array([self._thrust, 0.0, 0.0, 0.0]))


def hover_controller(scenario):
    return _HoverThrust(scenario)


def controller_without_target(scenario):
    """Lacks the desired_state input: MakeRecoveryDiagram must refuse it."""
    return _HoverThrust(scenario, with_desired_input=False)


NOT_CALLABLE = 3


def raises(scenario, plant=None):
    raise RuntimeError("the user's factory broke")


def returns_a_number(scenario):
    return 3


class _WrongSize(LeafSystem):
    def __init__(self):
        LeafSystem.__init__(self)
        self.DeclareVectorInputPort("quadrotor_state", 12)
        self.DeclareVectorInputPort("desired_state", 3)
        self.DeclareVectorOutputPort("thrust_and_torques", 4, lambda context, output: None)


def wrong_port_size(scenario):
    return _WrongSize()


class _FailsToCompute(_HoverThrust):
    def _calc(self, context, output):
        raise RuntimeError("the user's controller broke")


def controller_that_raises(scenario):
    """Builds, but its output raises in the first calculation of a run."""
    return _FailsToCompute(scenario)


class _NeverEnters(LeafSystem):
    """Holds the arm where it starts and says "not entered" with a time of 0
    beside the flag (what a user may well write for "not yet")."""

    def __init__(self, scenario, plant):
        LeafSystem.__init__(self)
        self._hold = np.concatenate([scenario.arm_initial_positions_rad, np.zeros(3)])
        self.DeclareVectorInputPort("quadrotor_state", 12)
        self.DeclareVectorInputPort("arm_state", 6)
        self.DeclareVectorOutputPort("desired_state", 6, self._desired)
        self.DeclareVectorOutputPort("scope_entry", 2, self._entry)

    def _desired(self, context, output):
        output.SetFromVector(self._hold)

    def _entry(self, context, output):
        output.SetFromVector([0.0, 0.0])


def planner_that_never_enters(scenario, plant):
    return _NeverEnters(scenario, plant)
