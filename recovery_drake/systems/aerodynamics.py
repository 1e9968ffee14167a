"""The air's systems: the rotor drag, the gusts (model/aerodynamics.py) and the
Dryden turbulence (model/turbulence.py)."""

import sys

import numpy as np
from pydrake.common import RandomDistribution
from pydrake.systems.framework import BasicVector_, LeafSystem_
from pydrake.systems.primitives import LinearSystem, RandomSource
from pydrake.systems.scalar_conversion import TemplateSystem

from recovery_drake.model.aerodynamics import (
    DragParameters,
    GustRow,
    air_velocity_in_carrier_frame,
    gust_velocity,
    rotor_drag_force,
)
from recovery_drake.model.frames import R_NG_turbulence_axes
from recovery_drake.model.state import QUADROTOR_STATE_SIZE, VECTOR3_SIZE
from recovery_drake.model.turbulence import (
    DrydenParameters,
    dryden_filter,
    low_altitude_parameters,
    stationary_covariance,
)
from recovery_drake.scenario import AirParameters, QuadrotorParameters
from recovery_drake.systems.names import DRYDEN_TURBULENCE, TURBULENCE_NOISE
from recovery_drake.systems.randomness import (
    TURBULENCE_INITIAL_STATE_STREAM,
    TURBULENCE_NOISE_STREAM,
    drake_generator,
    numpy_generator,
)


def drag_parameter_vector(air: AirParameters, mass_kg: float) -> np.ndarray:
    """The DragParameters vector of a scenario's air and quadrotor mass."""
    values = DragParameters.Zero()
    values.mass = float(mass_kg)
    values.d_x, values.d_y, values.d_z = (float(v) for v in air.rotor_drag_per_s)
    return np.array(values[:], dtype=float)


@TemplateSystem.define("AerodynamicDrag_", scope=sys.modules[__name__])
def AerodynamicDrag_(T):
    class Impl(LeafSystem_[T]):
        """The rotor drag on the quadrotor, from its velocity relative to the air.

        .. pydrake_system::

            name: AerodynamicDrag
            input_ports:
            - quadrotor_state
            - air_velocity
            output_ports:
            - drag_force

        ``air_velocity`` is the air's velocity through the carrier frame N
        (m/s); ``drag_force`` the force on the centre of mass along N (N).
        The mass and coefficients are a numeric parameter (DragParameters).
        """

        def _construct(
            self,
            air: AirParameters = None,
            mass_kg: float = QuadrotorParameters.mass_kg,
            *,
            parameter_vector=None,
            converter=None,
        ):
            LeafSystem_[T].__init__(self, converter)
            if parameter_vector is None:
                parameter_vector = drag_parameter_vector(air or AirParameters(), mass_kg)
            self._default_parameters = np.array(parameter_vector, dtype=float)
            self._parameter_index = self.DeclareNumericParameter(
                BasicVector_[T](self._default_parameters)
            )
            self._state_port = self.DeclareVectorInputPort("quadrotor_state", QUADROTOR_STATE_SIZE)
            self._air_port = self.DeclareVectorInputPort("air_velocity", VECTOR3_SIZE)
            self._force_port = self.DeclareVectorOutputPort(
                "drag_force", VECTOR3_SIZE, self._calc_force
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, parameter_vector=other._default_parameters, converter=converter)

        def get_quadrotor_state_input_port(self):
            return self._state_port

        def get_air_velocity_input_port(self):
            return self._air_port

        def get_drag_force_output_port(self):
            return self._force_port

        def get_mutable_parameter_vector(self, context):
            return context.get_mutable_numeric_parameter(int(self._parameter_index))

        def _calc_force(self, context, output):
            output.SetFromVector(
                rotor_drag_force(
                    self._state_port.Eval(context),
                    self._air_port.Eval(context),
                    context.get_numeric_parameter(int(self._parameter_index)).CopyToVector(),
                )
            )

    return Impl


AerodynamicDrag = AerodynamicDrag_[None]


def gust_table(air: AirParameters) -> np.ndarray:
    """The scenario's gusts as GustRow rows (directions normalised), (n, 6)."""
    rows = []
    for gust in air.gusts:
        direction = np.asarray(gust.direction, dtype=float)
        direction = direction / np.linalg.norm(direction)
        rows.append([gust.start_s, gust.length_m, gust.amplitude_m_per_s, *direction])
    return np.array(rows, dtype=float).reshape(-1, GUST_ROW_SIZE)


GUST_ROW_SIZE = len(GustRow.get_fields())


@TemplateSystem.define("WindGusts_", scope=sys.modules[__name__])
def WindGusts_(T):
    class Impl(LeafSystem_[T]):
        """The air velocity of the scenario's discrete gusts, a function of time.

        .. pydrake_system::

            name: WindGusts
            output_ports:
            - gust_velocity

        ``gust_velocity`` is the gusts' air velocity through N (m/s), the
        sum of gust_velocity over the table (model/aerodynamics.py).
        """

        def _construct(self, gusts=None, airspeed_m_per_s: float = 0.0, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._gusts = np.array(
                gusts if gusts is not None else np.zeros((0, GUST_ROW_SIZE)), dtype=float
            ).reshape(-1, GUST_ROW_SIZE)
            self._airspeed = float(airspeed_m_per_s)
            self._port = self.DeclareVectorOutputPort(
                "gust_velocity", VECTOR3_SIZE, self._calc, {self.time_ticket()}
            )

        def _construct_copy(self, other, converter=None):
            Impl._construct(
                self, gusts=other._gusts, airspeed_m_per_s=other._airspeed, converter=converter
            )

        def get_gust_velocity_output_port(self):
            return self._port

        def _calc(self, context, output):
            output.SetFromVector(gust_velocity(context.get_time(), self._gusts, self._airspeed))

    return Impl


WindGusts = WindGusts_[None]


def dryden_state_space(air: AirParameters):
    """The scenario's Dryden filters (model/turbulence.py) with their output in N.

    Returns:
        (A, B, C): the filters' state space for unit-intensity white noise in,
        the turbulence velocity along N's axes out (C = R_NG C_G).
    """
    turbulence = air.turbulence
    if turbulence.intensity == "custom":
        parameters = DrydenParameters(
            tuple(turbulence.sigma_m_per_s), tuple(turbulence.scale_length_m)
        )
    else:
        parameters = low_altitude_parameters(turbulence.intensity, turbulence.altitude_m)
    mean_air_N = air_velocity_in_carrier_frame(air.mean_wind_m_per_s, air.carrier_velocity_m_per_s)
    A, B, C_G = dryden_filter(parameters, air.airspeed())
    return A, B, R_NG_turbulence_axes(mean_air_N) @ C_G


# The Dryden filters' state: one for u, two each for v and w (model/turbulence.py).
DRYDEN_STATE_SIZE = 5


def _structure(matrix_index: int) -> np.ndarray:
    """Where dryden_filter's A (0) or B (1) can be non-zero: its own pattern,
    the same for every intensity, scale length and airspeed."""
    unit = DrydenParameters((1.0, 1.0, 1.0), (1.0, 1.0, 1.0))
    return dryden_filter(unit, 1.0)[matrix_index] != 0.0


class DrydenMatrices:
    """AddDrydenTurbulence's filters as one vector: A's and B / sqrt(h)'s
    entries where dryden_filter sets them, then C (which the wind's direction
    fills) by rows.

    The fused build (systems/fused.py) holds it as a Context parameter, so
    that one diagram runs any wind and intensity; ``of`` makes the vector of
    a scenario's air, an instance reads the matrices back (any scalar type;
    A's and B's other entries are 0).
    """

    _A, _B = _structure(0), _structure(1)

    def __init__(self, vector):
        self._vector = np.asarray(vector)

    @classmethod
    def of(cls, air: AirParameters) -> np.ndarray:
        A, B, C = dryden_state_space(air)
        B = B / np.sqrt(air.turbulence.noise_sample_period_s)
        return np.concatenate([A[cls._A], B[cls._B], C.ravel()])

    def _sparse(self, pattern, start):
        matrix = np.zeros(pattern.shape, dtype=object) + 0.0
        matrix[pattern] = self._vector[start : start + int(pattern.sum())]
        return matrix

    def A(self):
        return self._sparse(self._A, 0)

    def B(self):
        """B / sqrt(h): unit-intensity white noise from the held samples."""
        return self._sparse(self._B, int(self._A.sum()))

    def C(self):
        start = int(self._A.sum() + self._B.sum())
        return self._vector[start:].reshape(3, DRYDEN_STATE_SIZE)


def AddDrydenTurbulence(builder, air: AirParameters):
    """Adds the Dryden turbulence: Drake's RandomSource through a LinearSystem.

    ``turbulence_noise`` is a RandomSource of three independent standard
    normal samples, held for ``noise_sample_period_s`` = h; scaled by
    1/sqrt(h) (in the filter's B) they are white noise of unit intensity below
    about 1 / (2 h) Hz.  ``dryden_turbulence`` is the LinearSystem of
    dryden_state_space.  Both are C++ systems, double only: a diagram that
    holds them does not convert to AutoDiffXd or Expression.  Seed them with
    SeedDrydenTurbulence.

    Returns:
        The filter's output port: the turbulence velocity through N (m/s).
    """
    h = air.turbulence.noise_sample_period_s
    A, B, C = dryden_state_space(air)
    noise = builder.AddNamedSystem(
        TURBULENCE_NOISE, RandomSource(RandomDistribution.kGaussian, B.shape[1], h)
    )
    filters = builder.AddNamedSystem(
        DRYDEN_TURBULENCE,
        LinearSystem(A, B / np.sqrt(h), C, np.zeros((C.shape[0], B.shape[1]))),
    )
    builder.Connect(noise.get_output_port(), filters.get_input_port())
    return filters.get_output_port()


def SeedDrydenTurbulence(diagram, context, air: AirParameters, seed: int) -> None:
    """Seeds the turbulence a diagram holds and draws its filters' state from N(0, P).

    The noise's generator and the filters' initial state come from the seed's
    streams (systems/randomness.py); P is the filters' stationary covariance
    (model/turbulence.py), so the run starts in developed turbulence.  Does
    nothing when the diagram holds no turbulence.

    Args:
        diagram: a diagram with AddDrydenTurbulence's systems among its own.
        context: that diagram's context.
    """
    if not diagram.HasSubsystemNamed(TURBULENCE_NOISE):
        return
    noise = diagram.GetSubsystemByName(TURBULENCE_NOISE)
    filters = diagram.GetSubsystemByName(DRYDEN_TURBULENCE)
    noise.SetRandomContext(
        diagram.GetMutableSubsystemContext(noise, context),
        drake_generator(seed, TURBULENCE_NOISE_STREAM),
    )
    A, B, _ = dryden_state_space(air)
    # P is positive definite for these stable, controllable filters.
    L = np.linalg.cholesky(stationary_covariance(A, B))
    draw = numpy_generator(seed, TURBULENCE_INITIAL_STATE_STREAM).standard_normal(A.shape[0])
    diagram.GetMutableSubsystemContext(filters, context).SetContinuousState(L @ draw)
