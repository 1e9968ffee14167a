"""A once-only event held in a system's discrete state, found by a witness.

The IK planner (scope entry) and the capture monitor (capture) both need the
same thing: the first instant a distance-like function crosses zero from above,
kept in the Context as ``[fired, time]`` so that a Context fully describes a run
and one diagram can run many simulations.  EventLatch declares that state, the
witness function that isolates the crossing, an initialization event for a run
that starts already inside, and retires the witness once it has fired.
"""

import sys
from collections.abc import Callable

import numpy as np
from pydrake.systems.framework import (
    BasicVector_,
    EventStatus,
    LeafSystem_,
    UnrestrictedUpdateEvent_,
    WitnessFunctionDirection,
)
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.model.state import EventState

FIRED_INDEX = EventState.get_fields().index("fired")
TIME_INDEX = EventState.get_fields().index("time")


class EventLatch:
    """``[fired, time]`` discrete state set once, when ``signed_distance <= 0``.

    Args:
        system: the LeafSystem_[T] that owns the latch (call from _construct).
        T: the system's scalar type.
        description: what the event is, for Drake's witness logs.
        signed_distance: ``f(context) -> T``, positive before the event.
        output_port_name: the name of the ``[fired, time]`` output port.
        check_every_step: also test the condition at the start of every
            integration step.  A witness function sees a crossing only within
            a continuous step; an input that jumps at a discrete update (a
            sampled estimate) crosses between steps, so its latch must look
            at every step (it then fires at that step's time).
    """

    def __init__(
        self,
        system,
        T,
        description: str,
        signed_distance: Callable,
        output_port_name: str,
        check_every_step: bool = False,
        own_events: bool = True,
    ):
        self._signed_distance = signed_distance
        self._check_every_step = check_every_step
        initial = EventState.Zero()
        initial.time = np.nan
        self._index = system.DeclareDiscreteState(BasicVector_[T](np.array(initial[:], float)))
        # [fired, time] (EventState) on an output port: it depends on the
        # discrete state alone, so Drake caches it between events.
        self._output_port = system.DeclareStateOutputPort(output_port_name, self._index)
        system.DeclareInitializationUnrestrictedUpdateEvent(self._fire_if_inside)
        self._witness = None
        if not own_events:
            # The owner watches several latches with one witness and one
            # per-step check (systems/monitor.py): it calls fire_if_inside.
            return
        self._witness = system.MakeWitnessFunction(
            description,
            WitnessFunctionDirection.kPositiveThenNonPositive,
            signed_distance,
            UnrestrictedUpdateEvent_[T](self._fire),
        )
        if check_every_step:
            # A discrete update: the Simulator handles it after the step's
            # unrestricted updates (the estimator's, the other latches'), so it
            # sees the input as it is from this instant on, whatever the step
            # size; and it returns DidNothing unless it fires, so that the
            # Simulator writes nothing back and keeps its caches.
            system.DeclarePerStepDiscreteUpdateEvent(self._fire_if_newly_inside)

    @property
    def state_index(self):
        return self._index

    @property
    def check_every_step(self) -> bool:
        return self._check_every_step

    def signed_distance(self, context):
        """The latch's signed distance in a context (positive before the event)."""
        return self._signed_distance(context)

    def fire_if_inside(self, context, discrete_state) -> bool:
        """Latches ``[1, now]`` into ``discrete_state`` (the owner's
        DiscreteValues) if not yet fired and the distance is at or below 0;
        returns whether it fired."""
        if self.fired_value(context) > 0.5 or not self._signed_distance(context) <= 0.0:
            return False
        latched = EventState.Zero()
        latched.fired = 1.0
        latched.time = context.get_time()
        discrete_state.get_mutable_vector(self._index).SetFromVector(
            np.array(latched[:], dtype=float)
        )
        return True

    @property
    def output_port(self):
        """The ``[fired, time]`` output port (EventState layout)."""
        return self._output_port

    def fired_value(self, context):
        """The ``fired`` flag as the context's scalar type (1 once fired, else 0)."""
        return context.get_discrete_state(self._index).GetAtIndex(FIRED_INDEX)

    def read(self, context):
        """Returns (fired, time_s); time is NaN before the event."""
        values = context.get_discrete_state(self._index).CopyToVector()
        return bool(values[FIRED_INDEX] > 0.5), values[TIME_INDEX]

    def witness_functions(self, context) -> list:
        """For DoGetWitnessFunctions: the witness until it fires, then none.

        Only simulators ask, and they run on float or AutoDiffXd.
        """
        return [] if self.fired_value(context) > 0.5 else [self._witness]

    def _fire(self, context, event, state):
        fired, _ = self.read(context)
        if not fired:
            latched = EventState.Zero()
            latched.fired = 1.0
            latched.time = context.get_time()
            state.get_mutable_discrete_state(self._index).set_value(
                np.array(latched[:], dtype=float)
            )

    def _fire_if_newly_inside(self, context, discrete_state):
        if self.fire_if_inside(context, discrete_state):
            return EventStatus.Succeeded()
        return EventStatus.DidNothing()

    def _fire_if_inside(self, context, state):
        if self._signed_distance(context) <= 0.0:
            self._fire(context, None, state)
        return EventStatus.Succeeded()


@TemplateSystem.define("EventLatchSystem_", scope=sys.modules[__name__])
def EventLatchSystem_(T):
    class Impl(LeafSystem_[T]):
        """An EventLatch on its own: fires when its input falls to zero or below.

        .. pydrake_system::

            name: EventLatchSystem
            input_ports:
            - signed_distance
            output_ports:
            - event

        The compiled systems (systems/compiled.py) compute their signed
        distance in a SymbolicVectorSystem and latch it here, since a
        SymbolicVectorSystem holds neither discrete state nor witness
        functions.  ``event`` is ``[fired, time]`` (EventState), named by
        ``output_port_name``.
        """

        # Its state changes at events, not on a clock (simulator.records_after_updates).
        EVENT_DRIVEN = True

        def _construct(
            self,
            description="event",
            output_port_name="event",
            check_every_step=False,
            converter=None,
        ):
            LeafSystem_[T].__init__(self, converter)
            self._description = description
            self._output_port_name = output_port_name
            self._check_every_step = check_every_step
            self._distance_port = self.DeclareVectorInputPort("signed_distance", 1)
            self._latch = EventLatch(
                self,
                T,
                description,
                lambda context: self._distance_port.Eval(context)[0],
                output_port_name=output_port_name,
                check_every_step=check_every_step,
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                description=other._description,
                output_port_name=other._output_port_name,
                check_every_step=other._check_every_step,
                converter=converter,
            )

        @property
        def latch(self) -> EventLatch:
            return self._latch

        def DoGetWitnessFunctions(self, context):
            return self._latch.witness_functions(context)

    return Impl


EventLatchSystem = EventLatchSystem_[None]
