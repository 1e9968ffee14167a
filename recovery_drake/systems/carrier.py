"""The carrier's manoeuvres as systems: the fictitious forces in its frame N.

model/carrier.py holds the equations.  Three SymbolicVectorSystems, C++ for
both backends (each is a function of time, or of time and the arm's angles,
with nothing to read in Python): the force ``-m a_C(t)`` on the quadrotor,
the change ``-(v_C(t) - v_C(0))`` of the air's velocity through N, and the
arm's generalized force ``sum_i J_i(q)^T m_i (-a_C(t))`` from the plant's
own (symbolic) Jacobians of its links' centres of mass.
"""

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.symbolic import Expression, MakeVectorVariable, Variable
from pydrake.systems.primitives import SymbolicVectorSystem

from recovery_drake.model import frames
from recovery_drake.model.carrier import (
    MANOEUVRE_ROW_SIZE,
    carrier_acceleration,
    carrier_inertial_force,
    carrier_velocity_change,
)
from recovery_drake.scenario import Scenario
from recovery_drake.systems.compiled import _expressions, _tracing


def manoeuvre_table(scenario: Scenario) -> np.ndarray:
    """The scenario's carrier manoeuvres as ManoeuvreRow rows, (n, 5)."""
    rows = [
        [m.start_s, m.duration_s, *m.peak_acceleration_m_per_s2]
        for m in scenario.carrier_manoeuvres
    ]
    return np.array(rows, dtype=float).reshape(-1, MANOEUVRE_ROW_SIZE)


def _of_time(function) -> SymbolicVectorSystem:
    """A stateless SymbolicVectorSystem whose output is ``function(t)``."""
    t = Variable("t")
    with _tracing():
        values = function(Expression(t))
    return SymbolicVectorSystem(time=t, dynamics=_expressions([0.0]), output=_expressions(values))


def CarrierInertialForce(scenario: Scenario) -> SymbolicVectorSystem:
    """``-m a_C(t)`` on the quadrotor, along N (N): its output ``y0``."""
    table = manoeuvre_table(scenario)
    mass = scenario.quadrotor.mass_kg
    return _of_time(lambda t: carrier_inertial_force(t, table, mass))


def CarrierAirVelocityChange(scenario: Scenario) -> SymbolicVectorSystem:
    """The change of the air's velocity through N, ``-(v_C(t) - v_C(0))`` (m/s)."""
    table = manoeuvre_table(scenario)
    return _of_time(lambda t: -carrier_velocity_change(t, table))


def trace_arm_carrier_forces(plant: MultibodyPlant, scenario: Scenario, q, t) -> np.ndarray:
    """``sum_i J_i(q)^T m_i (-a_C_W(t))`` as Expressions of q and t (ArmCarrierForces)."""
    table = manoeuvre_table(scenario)
    symbolic = plant.ToSymbolic()
    context = symbolic.CreateDefaultContext()
    symbolic.SetPositions(context, q)
    field_W = frames.R_WN.matrix() @ (-carrier_acceleration(t, table))
    tau = np.array([Expression(0.0)] * plant.num_positions())
    world = symbolic.world_frame()
    for index in symbolic.GetBodyIndices(symbolic.GetModelInstanceByName("recovery_arm")):
        body = symbolic.get_body(index)
        mass = plant.get_body(index).default_mass()
        if mass == 0.0:
            continue
        p_BoBcm_B = plant.get_body(index).default_com()
        J = symbolic.CalcJacobianTranslationalVelocity(
            context, JacobianWrtVariable.kV, body.body_frame(), p_BoBcm_B, world, world
        )
        tau = tau + mass * (J.T @ field_W)
    return tau


def ArmCarrierForces(plant: MultibodyPlant, scenario: Scenario) -> SymbolicVectorSystem:
    """The arm's generalized force of the field ``-a_C(t)``: input [q, v], output tau.

    ``tau = sum_i J_i(q)^T m_i (-a_C_W(t))``, J_i the translational Jacobian
    of link i's centre of mass in W (the plant's own, traced symbolically),
    a_C_W = R_WN a_C.  It goes into the plant's applied_generalized_force.
    """
    q = MakeVectorVariable(plant.num_positions(), "q")
    v = MakeVectorVariable(plant.num_velocities(), "v")
    t = Variable("t")
    with _tracing():
        tau = trace_arm_carrier_forces(plant, scenario, _expressions(q), Expression(t))
    return SymbolicVectorSystem(
        time=t,
        input=np.concatenate([q, v]),
        dynamics=_expressions([0.0]),
        output=_expressions(tau),
    )
