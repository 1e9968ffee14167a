"""The quadrotor LeafSystem: structure, Appendix 1 derivatives, scalar types."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd
from pydrake.symbolic import Expression, Variable
from pydrake.systems.primitives import Linearize

from recovery_drake.model.state import QUADROTOR_STATE_SIZE as STATE_SIZE
from recovery_drake.scenario import QuadrotorParameters
from recovery_drake.systems.quadrotor import Quadrotor, Quadrotor_

G = 9.81


def appendix1_by_hand(x, u, f, m, Ixx, Iyy, Izz, sign):
    """Appendix 1 written out again, term by term, with Omega = 0."""
    phi, th, psi, p, q, r = x[:6]
    F, t1, t2, t3 = u
    return np.array(
        [
            p + q * np.sin(phi) * np.tan(th) + r * np.cos(phi) * np.tan(th),
            q * np.cos(phi) - r * np.sin(phi),
            (q * np.sin(phi) + r * np.cos(phi)) / np.cos(th),
            ((Iyy - Izz) * q * r) / Ixx + t1 / Ixx,
            ((Izz - Ixx) * p * r) / Iyy + t2 / Iyy,
            ((Ixx - Iyy) * p * q) / Izz + t3 / Izz,
            x[9],
            x[10],
            x[11],
            sign * (np.cos(phi) * np.sin(th) * np.cos(psi) + np.sin(phi) * np.sin(psi)) * F / m
            + f[0] / m,
            sign * (np.cos(phi) * np.sin(th) * np.sin(psi) - np.sin(phi) * np.cos(psi)) * F / m
            + f[1] / m,
            G - np.cos(phi) * np.cos(th) * F / m + f[2] / m,
        ]
    )


def test_ports_and_state():
    quadrotor = Quadrotor()
    assert quadrotor.num_input_ports() == 2
    assert quadrotor.get_input_port(0).get_name() == "thrust_and_torques"
    assert quadrotor.get_input_port(0).size() == 4
    assert quadrotor.get_input_port(1).get_name() == "external_force"
    assert quadrotor.get_output_port(0).get_name() == "state"
    assert quadrotor.get_output_port(0).size() == STATE_SIZE
    assert quadrotor.CreateDefaultContext().num_continuous_states() == 12


@pytest.mark.parametrize("model, sign", [("as_printed", 1.0), ("rigid_body", -1.0)])
def test_derivatives_match_appendix1(model, sign):
    params = QuadrotorParameters()
    quadrotor = Quadrotor(parameters=params, horizontal_model=model)
    context = quadrotor.CreateDefaultContext()
    rng = np.random.default_rng(7)
    for _ in range(25):
        x = rng.uniform(-1.0, 1.0, 12)
        u = rng.uniform([0, -2, -2, -2], [40, 2, 2, 2])
        f = rng.uniform(-3, 3, 3)
        context.SetContinuousState(x)
        quadrotor.get_input_port(0).FixValue(context, u)
        quadrotor.get_input_port(1).FixValue(context, f)
        xdot = quadrotor.EvalTimeDerivatives(context).CopyToVector()
        expected = appendix1_by_hand(
            x, u, f, params.mass_kg, params.Ixx_kg_m2, params.Iyy_kg_m2, params.Izz_kg_m2, sign
        )
        np.testing.assert_allclose(xdot, expected, rtol=1e-12, atol=1e-12)


def test_rigid_body_model_is_newtons_law():
    """rigid_body: acceleration = R_NB (0, 0, -F) / m + g z_N."""
    from recovery_drake.model.frames import R_NB_from_euler

    quadrotor = Quadrotor(horizontal_model="rigid_body")
    context = quadrotor.CreateDefaultContext()
    x = np.zeros(12)
    x[:3] = [0.3, -0.2, 0.7]
    context.SetContinuousState(x)
    quadrotor.get_input_port(0).FixValue(context, [20.0, 0, 0, 0])
    quadrotor.get_input_port(1).FixValue(context, np.zeros(3))
    a = quadrotor.EvalTimeDerivatives(context).CopyToVector()[9:12]
    R = R_NB_from_euler(*x[:3]).matrix()
    np.testing.assert_allclose(a, R @ [0, 0, -20.0] / 1.64 + [0, 0, G], atol=1e-12)


def test_unconnected_external_force_is_zero():
    quadrotor = Quadrotor()
    context = quadrotor.CreateDefaultContext()
    quadrotor.get_input_port(0).FixValue(context, [1.64 * G, 0, 0, 0])
    np.testing.assert_allclose(quadrotor.EvalTimeDerivatives(context).CopyToVector(), 0, atol=1e-12)


def test_mass_is_a_context_parameter():
    quadrotor = Quadrotor()
    context = quadrotor.CreateDefaultContext()
    quadrotor.get_input_port(0).FixValue(context, [1.64 * G, 0, 0, 0])
    quadrotor.get_mutable_parameter_vector(context).SetAtIndex(0, 2.0 * 1.64)
    zdd = quadrotor.EvalTimeDerivatives(context).CopyToVector()[11]
    assert zdd == pytest.approx(G / 2)


def test_scalar_conversion_and_linearization_at_hover():
    quadrotor = Quadrotor()
    assert isinstance(quadrotor.ToAutoDiffXd(), Quadrotor_[AutoDiffXd])
    assert isinstance(quadrotor.ToSymbolic(), Quadrotor_[Expression])
    context = quadrotor.CreateDefaultContext()
    quadrotor.get_input_port(0).FixValue(context, [1.64 * G, 0, 0, 0])
    quadrotor.get_input_port(1).FixValue(context, np.zeros(3))
    linear = Linearize(
        quadrotor,
        context,
        input_port_index=quadrotor.get_input_port(0).get_index(),
        output_port_index=quadrotor.get_output_port(0).get_index(),
    )
    A, B = linear.A(), linear.B()
    # Printed signs: xddot = +g theta, yddot = -g phi; zddot = -F/m.
    assert A[9, 1] == pytest.approx(G)
    assert A[10, 0] == pytest.approx(-G)
    assert B[11, 0] == pytest.approx(-1 / 1.64)
    assert B[3, 1] == pytest.approx(1 / 0.044)


def test_symbolic_derivatives():
    quadrotor = Quadrotor().ToSymbolic()
    context = quadrotor.CreateDefaultContext()
    theta, F = Variable("theta"), Variable("F")
    x = [Expression(0.0)] * 12
    x[1] = Expression(theta)
    context.SetContinuousState(x)
    quadrotor.get_input_port(0).FixValue(context, [Expression(F), 0, 0, 0])
    quadrotor.get_input_port(1).FixValue(context, [Expression(0.0)] * 3)
    xdot = quadrotor.EvalTimeDerivatives(context).CopyToVector()
    value = xdot[9].Evaluate({theta: 0.3, F: 10.0})
    assert value == pytest.approx(np.sin(0.3) * 10.0 / 1.64)
