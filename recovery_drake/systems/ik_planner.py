"""The arm's planner: analytic IK of the quadrotor's centre of mass (Appendix 3)."""

import sys

import numpy as np
from pydrake.math import RigidTransform
from pydrake.symbolic import Expression
from pydrake.systems.framework import (
    LeafSystem_,
)
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.model import frames
from recovery_drake.model.arm_kinematics import ELBOW_SIGN, JOINT_VELOCITY_REFERENCES, ArmKinematics
from recovery_drake.model.scalar import select
from recovery_drake.model.state import (
    ARM_JOINT_COUNT,
    ARM_STATE_SIZE,
    POSITION,
    QUADROTOR_STATE_SIZE,
    VELOCITY,
    ArmState,
)
from recovery_drake.systems.event_latch import EventLatch


@TemplateSystem.define("IkPlanner_", scope=sys.modules[__name__])
def IkPlanner_(T):
    class Impl(LeafSystem_[T]):
        """Desired joint state that puts the arm tip on the quadrotor's CoM.

        .. pydrake_system::

            name: IkPlanner
            input_ports:
            - quadrotor_state
            - arm_state
            output_ports:
            - desired_state
            - scope_entry

        Until the quadrotor's centre of mass enters the arm's reach (the ball
        of radius ``l2 + l3`` about the shoulder S) the planner holds the
        arm's initial configuration.  The entry is found by a witness function
        during the simulation; it sets the discrete state
        ``[engaged, scope_entry_time]`` (NaN before entry), and once engaged
        the planner stays engaged, so a Context holds the whole history.
        Engaged, the desired positions are the corrected Appendix 3 IK
        (arm_kinematics) of the CoM mapped to the nearest reachable point; the
        desired rates are zero, or the CoM's velocity mapped through the
        arm's Jacobian (``joint_velocity_reference="jacobian"``).
        ``arm_state`` is the plant's ``[q, v]``; only q1 is read, to keep the
        yaw when the CoM is straight above the base axis.
        """

        # Its state changes at events, not on a clock (simulator.records_after_updates).
        EVENT_DRIVEN = True

        def _construct(
            self,
            X_NA: RigidTransform = None,
            hold_positions=(0.0, 0.0, 0.0),
            elbow_branch: str = "positive",
            joint_velocity_reference: str = "zero",
            link_lengths_m=None,
            check_every_step: bool = False,
            converter=None,
        ):
            LeafSystem_[T].__init__(self, converter)
            self._check_every_step = check_every_step
            if elbow_branch not in ELBOW_SIGN:
                raise ValueError(f"elbow_branch must be one of {sorted(ELBOW_SIGN)}")
            if joint_velocity_reference not in JOINT_VELOCITY_REFERENCES:
                raise ValueError(
                    f"joint_velocity_reference must be one of {JOINT_VELOCITY_REFERENCES}"
                )
            self._mount = frames.ArmMount(X_NA)
            self._hold_positions = np.array(hold_positions, dtype=float)
            self._hold_state = np.concatenate([self._hold_positions, np.zeros(ARM_JOINT_COUNT)])
            self._elbow_branch = elbow_branch
            self._elbow_sign = ELBOW_SIGN[elbow_branch]
            self._velocity_reference = joint_velocity_reference
            self._link_lengths = link_lengths_m
            self._kinematics = ArmKinematics(link_lengths_m) if link_lengths_m else ArmKinematics()
            self._quadrotor_state_port = self.DeclareVectorInputPort(
                "quadrotor_state", QUADROTOR_STATE_SIZE
            )
            self._arm_state_port = self.DeclareVectorInputPort("arm_state", ARM_STATE_SIZE)
            self._engagement = EventLatch(
                self,
                T,
                "quadrotor enters the arm's reach",
                self._distance_outside_reach,
                output_port_name="scope_entry",
                check_every_step=check_every_step,
            )
            self._desired_state_port = self.DeclareVectorOutputPort(
                "desired_state",
                ARM_STATE_SIZE,
                self._calc_desired_state,
                {self.xd_ticket(), self.all_input_ports_ticket()},
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                X_NA=other._mount.X_NA,
                hold_positions=other._hold_positions,
                elbow_branch=other._elbow_branch,
                joint_velocity_reference=other._velocity_reference,
                link_lengths_m=other._link_lengths,
                check_every_step=other._check_every_step,
                converter=converter,
            )

        @property
        def kinematics(self) -> ArmKinematics:
            return self._kinematics

        def get_quadrotor_state_input_port(self):
            return self._quadrotor_state_port

        def get_arm_state_input_port(self):
            return self._arm_state_port

        def get_desired_state_output_port(self):
            return self._desired_state_port

        def get_scope_entry_output_port(self):
            """``[engaged, scope_entry_time_s]`` (EventState; time NaN before)."""
            return self._engagement.output_port

        def engagement(self, context):
            """Returns (engaged, scope_entry_time_s) from a context of this system."""
            return self._engagement.read(context)

        def DoGetWitnessFunctions(self, context):
            return self._engagement.witness_functions(context)

        def _p_A_quadrotor(self, context):
            x = self._quadrotor_state_port.Eval(context)
            return self._mount.p_AQ(x[POSITION])

        def _distance_outside_reach(self, context):
            return self._kinematics.distance_outside_reach(self._p_A_quadrotor(context))

        def _calc_desired_state(self, context, output):
            engaged_value = self._engagement.fired_value(context)
            symbolic = isinstance(engaged_value, Expression)
            if not symbolic and engaged_value < 0.5:
                # float and AutoDiffXd: the hold needs no IK.
                output.SetFromVector(self._hold_state + 0.0 * engaged_value)
                return
            kinematics = self._kinematics
            target = kinematics.nearest_reachable(self._p_A_quadrotor(context))
            q1_now = ArmState(self._arm_state_port.Eval(context)).q1
            q_d = kinematics.inverse(target, self._elbow_sign, q1_now)
            if self._velocity_reference == "jacobian":
                x = self._quadrotor_state_port.Eval(context)
                v_d = kinematics.joint_velocities(q_d, self._mount.v_A(x[VELOCITY]))
            else:
                v_d = np.zeros(ARM_JOINT_COUNT) + 0.0 * q_d
            desired = np.concatenate([q_d, v_d])
            if symbolic:
                engaged = engaged_value > 0.5
                desired = np.array(
                    [
                        select(engaged, value, hold)
                        for value, hold in zip(desired, self._hold_state, strict=True)
                    ]
                )
            output.SetFromVector(desired)

    return Impl


IkPlanner = IkPlanner_[None]
