"""The quadrotor's cascade controller, eqs (13)-(15) (model/cascade_law.py)."""

import sys

import numpy as np
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.model.cascade_law import (
    CASCADE_GAIN_SETS,
    CascadeParameters,
    cascade_control_law,
)
from recovery_drake.model.frames import GRAVITY_M_PER_S2
from recovery_drake.model.quadrotor_dynamics import HORIZONTAL_SIGN
from recovery_drake.model.state import (
    QUADROTOR_INPUT_SIZE,
    QUADROTOR_STATE_SIZE,
    QUADROTOR_TARGET_SIZE,
)
from recovery_drake.scenario import CascadeGains, QuadrotorParameters


def cascade_parameter_vector(gains: CascadeGains, mass_kg: float) -> np.ndarray:
    """The CascadeParameters vector of a scenario's gains and assumed mass."""
    values = CascadeParameters.Zero()
    values.mass = float(mass_kg)
    values.gravity = GRAVITY_M_PER_S2
    for gain_set, (p_name, d_name) in CASCADE_GAIN_SETS.items():
        p, d = getattr(gains, gain_set)
        setattr(values, p_name, float(p))
        setattr(values, d_name, float(d))
    values.min_cos_tilt = float(gains.min_cos_tilt)
    return np.array(values[:], dtype=float)


def set_gains(vector, gain_set: str, gains) -> None:
    """Writes one gain set's [P, D] pair into a CascadeParameters BasicVector."""
    if gain_set not in CASCADE_GAIN_SETS:
        raise ValueError(f"gain_set must be one of {list(CASCADE_GAIN_SETS)}, got {gain_set!r}")
    for name, value in zip(CASCADE_GAIN_SETS[gain_set], gains, strict=True):
        vector.SetAtIndex(CascadeParameters.get_fields().index(name), value)


def set_assumed_mass(vector, mass_kg) -> None:
    """Writes the assumed mass (eq 13b) into a CascadeParameters BasicVector."""
    vector.SetAtIndex(CascadeParameters.get_fields().index("mass"), mass_kg)


@TemplateSystem.define("CascadeController_", scope=sys.modules[__name__])
def CascadeController_(T):
    class Impl(LeafSystem_[T]):
        """Cascade position/attitude controller of section 3, eqs (13)-(15).

        .. pydrake_system::

            name: CascadeController
            input_ports:
            - quadrotor_state
            - desired_state
            output_ports:
            - thrust_and_torques

        ``quadrotor_state`` is the 12-state (QuadrotorState), ``desired_state``
        the target ``[x_d y_d z_d xdot_d ydot_d zdot_d]`` in N
        (QuadrotorTarget), ``thrust_and_torques`` u = [F tau_x tau_y tau_z].

        The assumed mass, gravity, gains and thrust guard are one numeric
        parameter of the Context (CascadeParameters), so a sweep or a mass
        study changes a Context, not the diagram: ``SetGains``,
        ``SetAssumedMass``, or ``get_mutable_parameters`` for a named view.
        """

        def _construct(
            self,
            gains: CascadeGains = None,
            mass_kg: float = QuadrotorParameters.mass_kg,
            horizontal_model: str = "as_printed",
            *,
            parameter_vector=None,
            converter=None,
        ):
            """``parameter_vector`` (CascadeParameters) replaces gains and mass."""
            LeafSystem_[T].__init__(self, converter)
            if horizontal_model not in HORIZONTAL_SIGN:
                raise ValueError(
                    f"horizontal_model must be one of {list(HORIZONTAL_SIGN)}, "
                    f"got {horizontal_model!r}"
                )
            if parameter_vector is None:
                parameter_vector = cascade_parameter_vector(
                    gains if gains is not None else CascadeGains(), mass_kg
                )
            self._default_parameters = np.array(parameter_vector, dtype=float)
            self._horizontal_model = horizontal_model
            self._horizontal_sign = HORIZONTAL_SIGN[horizontal_model]
            self._parameter_index = self.DeclareNumericParameter(
                BasicVector_[T](self._default_parameters)
            )
            self._state_port = self.DeclareVectorInputPort("quadrotor_state", QUADROTOR_STATE_SIZE)
            self._desired_port = self.DeclareVectorInputPort("desired_state", QUADROTOR_TARGET_SIZE)
            self._control_port = self.DeclareVectorOutputPort(
                "thrust_and_torques", QUADROTOR_INPUT_SIZE, self._calc_control
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self,
                horizontal_model=other._horizontal_model,
                parameter_vector=other._default_parameters,
                converter=converter,
            )

        @property
        def horizontal_model(self) -> str:
            return self._horizontal_model

        def default_parameters(self):
            """The CascadeParameters this system was built with (a copy)."""
            return CascadeParameters(self._default_parameters.copy())

        def get_parameters(self, context):
            """A named view (CascadeParameters) of the context's parameters."""
            return CascadeParameters(
                context.get_numeric_parameter(int(self._parameter_index)).CopyToVector()
            )

        def get_mutable_parameter_vector(self, context):
            """The context's parameter BasicVector (CascadeParameters layout)."""
            return context.get_mutable_numeric_parameter(int(self._parameter_index))

        def SetGains(self, context, gain_set: str, gains) -> None:
            """Sets one gain set to [P, D] in a context of this system.

            Args:
                context: this system's context.
                gain_set: a key of CASCADE_GAIN_SETS (``"K_xy"``, ...).
                gains: the [proportional, derivative] pair.
            """
            set_gains(self.get_mutable_parameter_vector(context), gain_set, gains)

        def SetAssumedMass(self, context, mass_kg) -> None:
            """Sets the mass the controller assumes (eq 13b) in a context.

            Args:
                context: this system's context.
                mass_kg: the assumed mass (the plant's own is the Quadrotor's
                    parameter, so the two can differ for a mismatch study).
            """
            set_assumed_mass(self.get_mutable_parameter_vector(context), mass_kg)

        def get_quadrotor_state_input_port(self):
            return self._state_port

        def get_desired_state_input_port(self):
            return self._desired_port

        def get_thrust_and_torques_output_port(self):
            return self._control_port

        def _calc_control(self, context, output):
            u = cascade_control_law(
                self._state_port.Eval(context),
                self._desired_port.Eval(context),
                context.get_numeric_parameter(int(self._parameter_index)).CopyToVector(),
                self._horizontal_sign,
            )
            output.SetFromVector(u)

    return Impl


CascadeController = CascadeController_[None]
