"""The gripper as a system: the grasp's forces and the latch of its loss (model/grasp.py).

``Grasp`` is a small Diagram: ``forces``, a SymbolicVectorSystem traced from
grasp_forces and grasp_margin (C++ for both backends), and ``lost``, an
EventLatchSystem that fires when the grasp force passes its limit.  The
gripper is closed from the capture on until it is lost.
"""

import numpy as np
from pydrake.symbolic import Expression, Variable
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, Multiplexer, SymbolicVectorSystem

from recovery_drake.model.arm_kinematics import ArmKinematics
from recovery_drake.model.frames import GRAVITY_M_PER_S2
from recovery_drake.model.grasp import grasp_forces, grasp_margin, handover_fraction
from recovery_drake.model.state import (
    ARM_STATE_SIZE,
    EVENT_STATE_SIZE,
    QUADROTOR_STATE_SIZE,
    VECTOR3_SIZE,
    ArmState,
    EventState,
    QuadrotorState,
)
from recovery_drake.scenario import GraspParameters
from recovery_drake.systems.compiled import (
    _expressions,
    _stateless_system,
    _tracing,
    _variables,
)
from recovery_drake.systems.event_latch import EventLatchSystem


class Grasp(Diagram):
    """The grasp's force on the quadrotor and on the arm, and whether it was lost.

    .. pydrake_system::

        name: Grasp
        input_ports:
        - arm_state
        - quadrotor_state
        - capture
        output_ports:
        - force_on_quadrotor
        - arm_generalized_force
        - grasp_lost

    ``force_on_quadrotor`` is f_Q along N (N); ``arm_generalized_force`` the
    joint torques of -f_Q at the tip (N m); ``grasp_lost`` is ``[lost, time]``.
    """

    def __init__(self, grasp: GraspParameters, X_NA, link_lengths_m):
        Diagram.__init__(self)
        kinematics = ArmKinematics(link_lengths_m)
        R_NA = X_NA.rotation().matrix()
        p_NA = X_NA.translation()
        with _tracing():
            arm, arm_e = _variables("arm", ArmState)
            quad, quad_e = _variables("quad", QuadrotorState)
            capture, capture_e = _variables("capture", EventState)
            lost, lost_e = _variables("lost", EventState)
            closed = capture_e[0] * (1.0 - lost_e[0])
            f_Q, tau = grasp_forces(
                arm_e,
                quad_e,
                closed,
                grasp.stiffness_N_per_m,
                grasp.damping_N_s_per_m,
                kinematics,
                R_NA,
                p_NA,
            )
            margin = grasp_margin(f_Q, grasp.max_force_N)
        builder = DiagramBuilder()
        inputs = builder.AddNamedSystem(
            "inputs",
            Multiplexer([ARM_STATE_SIZE, QUADROTOR_STATE_SIZE, EVENT_STATE_SIZE, EVENT_STATE_SIZE]),
        )
        forces = builder.AddNamedSystem(
            "forces",
            _stateless_system(
                np.concatenate([arm, quad, capture, lost]), np.concatenate([f_Q, tau, [margin]])
            ),
        )
        split = builder.AddNamedSystem("outputs", Demultiplexer([VECTOR3_SIZE, VECTOR3_SIZE, 1]))
        latch = builder.AddNamedSystem(
            "lost",
            # The gripper closes at the capture, a discrete update: a force
            # past the limit from that instant is a jump no witness sees, so
            # the latch also looks at every step.
            EventLatchSystem(
                description="the grasp force passes its limit",
                output_port_name="grasp_lost",
                check_every_step=True,
            ),
        )
        builder.Connect(inputs.get_output_port(), forces.get_input_port())
        builder.Connect(forces.get_output_port(), split.get_input_port())
        builder.Connect(split.get_output_port(2), latch.get_input_port())
        builder.Connect(latch.get_output_port(), inputs.get_input_port(3))
        self._arm_index = builder.ExportInput(inputs.get_input_port(0), "arm_state")
        self._quad_index = builder.ExportInput(inputs.get_input_port(1), "quadrotor_state")
        self._capture_index = builder.ExportInput(inputs.get_input_port(2), "capture")
        self._force_index = builder.ExportOutput(split.get_output_port(0), "force_on_quadrotor")
        self._tau_index = builder.ExportOutput(split.get_output_port(1), "arm_generalized_force")
        self._lost_index = builder.ExportOutput(latch.get_output_port(), "grasp_lost")
        builder.BuildInto(self)

    def get_arm_state_input_port(self):
        return self.get_input_port(self._arm_index)

    def get_quadrotor_state_input_port(self):
        return self.get_input_port(self._quad_index)

    def get_capture_input_port(self):
        return self.get_input_port(self._capture_index)

    def get_force_on_quadrotor_output_port(self):
        return self.get_output_port(self._force_index)

    def get_arm_generalized_force_output_port(self):
        return self.get_output_port(self._tau_index)

    def get_grasp_lost_output_port(self):
        return self.get_output_port(self._lost_index)


def trace_handover(t, u, capture, lost, target, delay_s, duration_s, blended) -> list:
    """``(1 - s) u + s target`` in the ``blended`` entries (the others pass u),
    with s = handover_fraction (model/grasp.py)."""
    s = handover_fraction(t, capture, lost, delay_s, duration_s)
    return [
        (1.0 - s) * u[i] + s * float(target[i]) if i in blended else u[i] for i in range(len(u))
    ]


def _handover_system(grasp: GraspParameters, size_n: int, target, delay_s, duration_s, blended):
    """trace_handover as a SymbolicVectorSystem with input [u (n), capture (2),
    lost (2)] and time."""
    t = Variable("t")
    with _tracing():
        u, u_e = _variables("u", size_n)
        capture, capture_e = _variables("capture", EventState)
        lost, lost_e = _variables("lost", EventState)
        out = trace_handover(
            Expression(t), u_e, capture_e, lost_e, target, delay_s, duration_s, blended
        )
    return SymbolicVectorSystem(
        time=t,
        input=np.concatenate([u, capture, lost]),
        dynamics=_expressions([0.0]),
        output=_expressions(out),
    )


class GraspHandover(Diagram):
    """Once the grasp holds: a blend from a signal to a target (model/grasp.py).

    .. pydrake_system::

        name: GraspHandover
        input_ports:
        - u
        - capture
        - grasp_lost
        output_ports:
        - y

    Used twice: the quadrotor's thrust ramps to idle (``blended=(0,)``: its
    attitude loop's torques pass, and keep it level in the gripper, which
    holds its centre of mass and not its attitude), and the arm's desired
    state moves to the stow pose, each ``confirmation_s`` after the capture,
    over its own duration.  ``blended``: the entries that move to the target
    (default all).
    """

    def __init__(self, grasp: GraspParameters, target, duration_s, blended=None):
        Diagram.__init__(self)
        n = len(target)
        builder = DiagramBuilder()
        inputs = builder.AddNamedSystem(
            "inputs", Multiplexer([n, EVENT_STATE_SIZE, EVENT_STATE_SIZE])
        )
        blend = builder.AddNamedSystem(
            "blend",
            _handover_system(
                grasp,
                n,
                target,
                grasp.confirmation_s,
                duration_s,
                tuple(range(n)) if blended is None else tuple(blended),
            ),
        )
        builder.Connect(inputs.get_output_port(), blend.get_input_port())
        self._u = builder.ExportInput(inputs.get_input_port(0), "u")
        self._capture = builder.ExportInput(inputs.get_input_port(1), "capture")
        self._lost = builder.ExportInput(inputs.get_input_port(2), "grasp_lost")
        self._y = builder.ExportOutput(blend.get_output_port(), "y")
        builder.BuildInto(self)

    def get_u_input_port(self):
        return self.get_input_port(self._u)

    def get_capture_input_port(self):
        return self.get_input_port(self._capture)

    def get_grasp_lost_input_port(self):
        return self.get_input_port(self._lost)

    def get_y_output_port(self):
        return self.get_output_port(self._y)


# The entries of [F, tau_x, tau_y, tau_z] that ramp to idle once held: the thrust.
IDLE_BLENDED = (0,)


def idle_thrust(grasp: GraspParameters, quadrotor) -> np.ndarray:
    """[F_idle, 0, 0, 0]: the idle fraction of the hover thrust m g (the
    torques are not blended to it: IDLE_BLENDED)."""
    return np.array([grasp.idle_thrust_fraction * quadrotor.mass_kg * GRAVITY_M_PER_S2, 0, 0, 0])


def stow_state(grasp: GraspParameters) -> np.ndarray:
    """[q_stow, 0]: the arm's desired state when stowed."""
    return np.concatenate([np.asarray(grasp.stow_positions_rad, dtype=float), np.zeros(3)])
