"""Capture detection, assumption (8): the tip comes within a radius of the CoM."""

import sys

from pydrake.math import RigidTransform
from pydrake.systems.framework import (
    LeafSystem_,
)
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ArmKinematics
from recovery_drake.model.grasp import soft_catch_margin, tip_velocity
from recovery_drake.model.scalar import norm
from recovery_drake.model.state import (
    ARM_STATE_SIZE,
    JOINT_ANGLES,
    POSITION,
    QUADROTOR_STATE_SIZE,
    VELOCITY,
    TipPosition,
    size,
)
from recovery_drake.scenario import Scenario
from recovery_drake.systems.event_latch import EventLatch


@TemplateSystem.define("CaptureMonitor_", scope=sys.modules[__name__])
def CaptureMonitor_(T):
    class Impl(LeafSystem_[T]):
        """Finds the first instant the arm tip is within the capture radius.

        .. pydrake_system::

            name: CaptureMonitor
            input_ports:
            - quadrotor_state
            - arm_state
            output_ports:
            - tip_position
            - tip_to_quadrotor_distance
            - capture

        ``tip_position`` is p_NT, the tip in the carrier's NED frame N.  A
        witness function on ``|p_NT - p_NQ| - capture_radius`` stops the
        integrator at the crossing and records ``[captured, capture_time]``
        in the discrete state (NaN time before capture).  Assumption (8):
        capture depends on this distance only, whatever the other states;
        with ``max_capture_speed_m_per_s`` (a gripper's soft catch) the
        relative speed must also be below it (model/grasp.soft_catch_margin).
        """

        # Its state changes at events, not on a clock (simulator.records_after_updates).
        EVENT_DRIVEN = True

        def _construct(
            self,
            X_NA: RigidTransform = None,
            capture_radius_m: float = Scenario.capture_radius_m,
            link_lengths_m=None,
            max_capture_speed_m_per_s=None,
            converter=None,
        ):
            LeafSystem_[T].__init__(self, converter)
            self._max_speed = max_capture_speed_m_per_s
            self._mount = frames.ArmMount(X_NA)
            self._capture_radius = float(capture_radius_m)
            self._link_lengths = link_lengths_m
            self._kinematics = ArmKinematics(link_lengths_m) if link_lengths_m else ArmKinematics()
            self._quadrotor_state_port = self.DeclareVectorInputPort(
                "quadrotor_state", QUADROTOR_STATE_SIZE
            )
            self._arm_state_port = self.DeclareVectorInputPort("arm_state", ARM_STATE_SIZE)
            self._capture = EventLatch(
                self,
                T,
                "arm tip within the capture radius",
                self._distance_outside_capture,
                output_port_name="capture",
            )
            self._tip_port = self.DeclareVectorOutputPort(
                "tip_position",
                size(TipPosition),
                self._calc_tip_position,
                {self.all_input_ports_ticket()},
            )
            self._distance_port = self.DeclareVectorOutputPort(
                "tip_to_quadrotor_distance",
                1,
                self._calc_distance_output,
                {self.all_input_ports_ticket()},
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                X_NA=other._mount.X_NA,
                capture_radius_m=other._capture_radius,
                link_lengths_m=other._link_lengths,
                max_capture_speed_m_per_s=other._max_speed,
                converter=converter,
            )

        @property
        def capture_radius(self) -> float:
            return self._capture_radius

        def get_quadrotor_state_input_port(self):
            return self._quadrotor_state_port

        def get_arm_state_input_port(self):
            return self._arm_state_port

        def get_tip_position_output_port(self):
            return self._tip_port

        def get_tip_to_quadrotor_distance_output_port(self):
            return self._distance_port

        def get_capture_output_port(self):
            """``[captured, capture_time_s]`` (EventState; time NaN before)."""
            return self._capture.output_port

        def capture(self, context):
            """Returns (captured, capture_time_s) from a context of this system."""
            return self._capture.read(context)

        def DoGetWitnessFunctions(self, context):
            return self._capture.witness_functions(context)

        def _p_NT(self, context):
            q = self._arm_state_port.Eval(context)[JOINT_ANGLES]
            return self._mount.p_NQ(self._kinematics.forward(q))

        def _distance(self, context):
            return norm(self._p_NT(context) - self._quadrotor_state_port.Eval(context)[POSITION])

        def _calc_tip_position(self, context, output):
            output.SetFromVector(self._p_NT(context))

        def _calc_distance_output(self, context, output):
            output.SetFromVector([self._distance(context)])

        def _distance_outside_capture(self, context):
            speed = None
            if self._max_speed is not None:
                arm = self._arm_state_port.Eval(context)
                v_NT = tip_velocity(arm, self._kinematics, self._mount.X_NA.rotation().matrix())
                speed = norm(v_NT - self._quadrotor_state_port.Eval(context)[VELOCITY])
            return soft_catch_margin(
                self._distance(context), speed, self._capture_radius, self._max_speed
            )

    return Impl


CaptureMonitor = CaptureMonitor_[None]
