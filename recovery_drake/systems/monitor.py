"""One monitor for the fused build: scope entry, capture, the grasp's loss, the outcome.

The fused recovery diagram (systems/fused.py) keeps its once-only events in
one system instead of one EventLatchSystem each and an OutcomeMonitor: the
same EventLatch (systems/event_latch.py) per event, fed by the signed
distances the fused kinematics compute in C++, and the same outcome
(systems/outcome.outcome_vector).  Fewer systems, fewer events to dispatch at
every step.
"""

import math
import sys

from pydrake.systems.framework import (
    BasicVector_,
    EventStatus,
    LeafSystem_,
    UnrestrictedUpdateEvent_,
    WitnessFunctionDirection,
)
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.model.state import (
    ARM_STATE_SIZE,
    QUADROTOR_STATE_SIZE,
    OutcomeState,
    size,
)
from recovery_drake.systems.event_latch import EventLatch
from recovery_drake.systems.outcome import outcome_vector


@TemplateSystem.define("RecoveryMonitor_", scope=sys.modules[__name__])
def RecoveryMonitor_(T):
    class Impl(LeafSystem_[T]):
        """The run's events and outcome, latched from signed distances.

        .. pydrake_system::

            name: RecoveryMonitor
            input_ports:
            - quadrotor_state
            - arm_state
            - event_distances
            output_ports:
            - scope_entry (with entry)
            - capture
            - grasp_lost (with a gripper)
            - outcome

        ``event_distances`` are the signed distances of the events, in this
        order: the scope entry's (the quadrotor's seen distance outside the
        arm's reach, compiled.trace_reach; unless ``entry`` is False), the
        capture's (model/grasp.soft_catch_margin) and with a gripper the
        grasp's (model/grasp.grasp_margin).  Each event fires the first time
        its distance falls to zero or below: one witness function on the
        smallest distance of the events yet to fire isolates the crossing,
        and, for the entry with a sampled estimate and for the grasp, one
        check at every step sees the jumps of a discrete update.
        ``scope_entry``, ``capture`` and ``grasp_lost`` are ``[fired,
        time]``; ``outcome`` is OutcomeState (systems/outcome.py),
        computed in double only.  The flown-away distance is a numeric
        parameter (set_max_distance).
        """

        # Its state changes at events, not on a clock (simulator.records_after_updates).
        EVENT_DRIVEN = True

        def _construct(
            self,
            rally_point=(0.0, 0.0, 0.0),
            max_distance_m=math.inf,
            grasp=False,
            check_entry_every_step=False,
            entry=True,
            converter=None,
        ):
            LeafSystem_[T].__init__(self, converter)
            self._grasp = bool(grasp)
            self._rally_point = [float(v) for v in rally_point]
            self._max_distance = float(max_distance_m)
            self._check_entry_every_step = bool(check_entry_every_step)
            self._has_entry = bool(entry)
            self._max_distance_index = self.DeclareNumericParameter(
                BasicVector_[T]([self._max_distance])
            )
            self._quadrotor_port = self.DeclareVectorInputPort(
                "quadrotor_state", QUADROTOR_STATE_SIZE
            )
            self._arm_port = self.DeclareVectorInputPort("arm_state", ARM_STATE_SIZE)
            # [entry, capture, grasp]: the signed distances of the events this
            # monitor latches.  Without ``entry`` the scope entry is a
            # planner's own (a strategy's, systems/strategies.py).
            events = [
                name
                for name, on in (("entry", self._has_entry), ("capture", True), ("grasp", grasp))
                if on
            ]
            self._distances_port = self.DeclareVectorInputPort("event_distances", len(events))

            def latch(name, description, port_name, check_every_step=False):
                index = events.index(name)
                return EventLatch(
                    self,
                    T,
                    description,
                    lambda context: self._distances_port.Eval(context)[index],
                    output_port_name=port_name,
                    check_every_step=check_every_step,
                    own_events=False,
                )

            self._entry = self._lost = None
            if self._has_entry:
                self._entry = latch(
                    "entry",
                    "quadrotor enters the arm's reach",
                    "scope_entry",
                    self._check_entry_every_step,
                )
            self._capture = latch("capture", "arm tip within the capture radius", "capture")
            if self._grasp:
                # The gripper closes at the capture, a discrete update: a
                # force past the limit from that instant is a jump no witness
                # sees, so this latch also looks at every step.
                self._lost = latch("grasp", "the grasp force passes its limit", "grasp_lost", True)
            # One witness for all the latches (EventLatch's, of the nearest
            # event), and one check at every step for those that need it.
            self._witness = self.MakeWitnessFunction(
                "the next of the run's events",
                WitnessFunctionDirection.kPositiveThenNonPositive,
                self._next_event_distance,
                UnrestrictedUpdateEvent_[T](self._fire_reached),
            )
            if any(latch.check_every_step for latch in self._latches()):
                self.DeclarePerStepDiscreteUpdateEvent(self._check_every_step)
            self._outcome_port = self.DeclareVectorOutputPort(
                "outcome",
                BasicVector_[T](size(OutcomeState)),
                self._calc_outcome,
                {
                    self.time_ticket(),
                    self.xd_ticket(),
                    self.input_port_ticket(self._quadrotor_port.get_index()),
                    self.input_port_ticket(self._arm_port.get_index()),
                },
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                rally_point=other._rally_point,
                max_distance_m=other._max_distance,
                grasp=other._grasp,
                check_entry_every_step=other._check_entry_every_step,
                entry=other._has_entry,
                converter=converter,
            )

        def _latches(self):
            return [latch for latch in (self._entry, self._capture, self._lost) if latch]

        def _unfired(self, context):
            return [latch for latch in self._latches() if latch.fired_value(context) <= 0.5]

        def DoGetWitnessFunctions(self, context):
            # Only simulators ask, and they run on float or AutoDiffXd.
            return [self._witness] if self._unfired(context) else []

        def _next_event_distance(self, context):
            """The smallest signed distance of the events yet to fire: it
            crosses zero first where the first of them does."""
            distances = self._distances_port.Eval(context)
            return min(
                distances[i]
                for i, latch in enumerate(self._latches())
                if latch.fired_value(context) <= 0.5
            )

        def _fire_reached(self, context, event, state):
            """Latches every event yet to fire whose distance is at or below 0
            (the witness's trigger: at the isolated time the crossing one is)."""
            values = state.get_mutable_discrete_state()
            for latch in self._unfired(context):
                latch.fire_if_inside(context, values)

        def _check_every_step(self, context, discrete_state):
            fired = [
                latch.fire_if_inside(context, discrete_state)
                for latch in self._unfired(context)
                if latch.check_every_step
            ]
            return EventStatus.Succeeded() if any(fired) else EventStatus.DidNothing()

        def get_quadrotor_state_input_port(self):
            return self._quadrotor_port

        def get_arm_state_input_port(self):
            return self._arm_port

        def get_event_distances_input_port(self):
            return self._distances_port

        def get_scope_entry_output_port(self):
            return self._entry.output_port if self._has_entry else None

        def get_capture_output_port(self):
            return self._capture.output_port

        def get_grasp_lost_output_port(self):
            return self._lost.output_port if self._grasp else None

        def get_outcome_output_port(self):
            return self._outcome_port

        def set_max_distance(self, context, max_distance_m: float) -> None:
            """Sets the flown-away distance from the rally point (m) in a context."""
            context.get_mutable_numeric_parameter(self._max_distance_index).SetAtIndex(
                0, float(max_distance_m)
            )

        def _calc_outcome(self, context, output):
            if T is not float:
                raise RuntimeError("the outcome port is computed in double only")
            lost = None
            if self._grasp:
                lost = context.get_discrete_state(self._lost.state_index).CopyToVector()
            output.SetFromVector(
                outcome_vector(
                    context.get_time(),
                    context.get_discrete_state(self._capture.state_index).CopyToVector(),
                    lost,
                    lambda: self._quadrotor_port.Eval(context),
                    lambda: self._arm_port.Eval(context),
                    self._rally_point,
                    context.get_numeric_parameter(self._max_distance_index).GetAtIndex(0),
                )
            )

    return Impl


RecoveryMonitor = RecoveryMonitor_[None]
