"""The run's outcome as an output port: captured, diverged, or still in flight.

A run ends in one of OUTCOMES: ``captured`` (the capture event fired,
assumption 8's grasp; it stays the outcome whatever follows, though nothing
yet holds the quadrotor to the tip after it), ``diverged`` (the
state left the model's domain, systems/divergence.py, before any capture) or
``missed`` (neither, by the end of the run).  The ``outcome`` port says
OutcomeState [code, time, reason]: code 1 captured (time: the capture time),
2 diverged (time: now; reason: the index in DIVERGENCE_REASONS), 0 in flight
(time and reason NaN); a run that ends in flight has missed.
"""

import math
import sys

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.model.state import (
    ARM_STATE_SIZE,
    EVENT_STATE_SIZE,
    QUADROTOR_STATE_SIZE,
    EventState,
    OutcomeState,
    size,
)
from recovery_drake.systems.divergence import DIVERGENCE_REASONS, divergence

# The outcomes a run ends in (summary.json's "outcome"): with a gripper
# (grasp.model: spring_damper) a capture ends "held" or "lost".
OUTCOMES = ("captured", "held", "lost", "missed", "diverged")
# The outcome port's codes.
IN_FLIGHT, CAPTURED, DIVERGED, HELD, LOST = 0.0, 1.0, 2.0, 3.0, 4.0


def outcome_name(code: float) -> str:
    """The OUTCOMES entry of the outcome port's code at the end of a run."""
    names = {CAPTURED: "captured", DIVERGED: "diverged", HELD: "held", LOST: "lost"}
    return names.get(float(code), "missed")


def outcome_vector(time, capture, lost, quadrotor_state, arm_state, rally_point, max_distance):
    """The OutcomeState [code, time, reason] of a run at ``time``.

    Args:
        capture: [captured, time] (EventState); lost: the grasp's [lost,
            time], or None without a gripper.
        quadrotor_state, arm_state: callables that return the states, called
            only while in flight (divergence's test needs them).
        rally_point, max_distance: divergence's flown-away test.
    """
    outcome = OutcomeState([IN_FLIGHT, math.nan, math.nan])
    capture = EventState(capture)
    if capture.fired == 1.0:
        outcome.code, outcome.time = CAPTURED, capture.time
        if lost is not None:
            lost = EventState(lost)
            if lost.fired == 1.0:
                outcome.code, outcome.time = LOST, lost.time
            else:
                outcome.code = HELD
    else:
        found = divergence(time, quadrotor_state(), arm_state(), rally_point, float(max_distance))
        if found is not None:
            outcome.code, outcome.time = DIVERGED, time
            outcome.reason = DIVERGENCE_REASONS.index(found[0])
    return np.asarray(outcome[:], dtype=float)


@TemplateSystem.define("OutcomeMonitor_", scope=sys.modules[__name__])
def OutcomeMonitor_(T):
    class Impl(LeafSystem_[T]):
        """The outcome of the run so far, from the capture event and the state.

        .. pydrake_system::

            name: OutcomeMonitor
            input_ports:
            - quadrotor_state
            - arm_state
            - capture
            output_ports:
            - outcome

        Evaluated only when read (nothing on the hot path depends on it).
        It converts to AutoDiffXd and Expression with the rest of the
        diagram, but its output is computed in double only.
        """

        # Its state changes at events, not on a clock (simulator.records_after_updates).
        EVENT_DRIVEN = True

        def _construct(
            self,
            rally_point=(0.0, 0.0, 0.0),
            max_distance_m=math.inf,
            grasp=False,
            converter=None,
        ):
            LeafSystem_[T].__init__(self, converter)
            self._grasp = bool(grasp)
            self._rally_point = [float(v) for v in rally_point]
            self._max_distance = float(max_distance_m)
            # The flown-away distance depends on the run's start: a numeric
            # parameter, so one diagram runs many starts (SetInitialConditions).
            self._max_distance_index = self.DeclareNumericParameter(
                BasicVector_[T]([self._max_distance])
            )
            self._quadrotor_port = self.DeclareVectorInputPort(
                "quadrotor_state", QUADROTOR_STATE_SIZE
            )
            self._arm_port = self.DeclareVectorInputPort("arm_state", ARM_STATE_SIZE)
            self._capture_port = self.DeclareVectorInputPort("capture", EVENT_STATE_SIZE)
            # With a gripper: [lost, time] of the grasp (systems/grasp.py).
            self._lost_port = (
                self.DeclareVectorInputPort("grasp_lost", EVENT_STATE_SIZE) if grasp else None
            )
            inputs = [self._quadrotor_port, self._arm_port, self._capture_port]
            inputs += [self._lost_port] if grasp else []
            # Its prerequisites, named, tell Drake the feedthrough without
            # evaluating the output symbolically (which it cannot be).
            self._outcome_port = self.DeclareVectorOutputPort(
                "outcome",
                BasicVector_[T](size(OutcomeState)),
                self._calc,
                {
                    self.time_ticket(),
                    *(self.input_port_ticket(port.get_index()) for port in inputs),
                },
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                rally_point=other._rally_point,
                max_distance_m=other._max_distance,
                grasp=other._grasp,
                converter=converter,
            )

        def get_quadrotor_state_input_port(self):
            return self._quadrotor_port

        def get_arm_state_input_port(self):
            return self._arm_port

        def get_capture_input_port(self):
            return self._capture_port

        def get_grasp_lost_input_port(self):
            return self._lost_port

        def get_outcome_output_port(self):
            return self._outcome_port

        def set_max_distance(self, context, max_distance_m: float) -> None:
            """Sets the flown-away distance from the rally point (m) in a context."""
            context.get_mutable_numeric_parameter(self._max_distance_index).SetAtIndex(
                0, float(max_distance_m)
            )

        def _calc(self, context, output):
            if T is not float:
                raise RuntimeError("the outcome port is computed in double only")
            output.SetFromVector(
                outcome_vector(
                    context.get_time(),
                    self._capture_port.Eval(context),
                    self._lost_port.Eval(context) if self._grasp else None,
                    lambda: self._quadrotor_port.Eval(context),
                    lambda: self._arm_port.Eval(context),
                    self._rally_point,
                    context.get_numeric_parameter(self._max_distance_index).GetAtIndex(0),
                )
            )

    return Impl


OutcomeMonitor = OutcomeMonitor_[None]
