"""The cascade controller, eqs (13)-(15), and its guards."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, InputPortSelection, OutputPortSelection
from pydrake.systems.primitives import ConstantVectorSource, Linearize

from recovery_drake.model.cascade_law import cascade_control_law
from recovery_drake.scenario import CascadeGains
from recovery_drake.systems.cascade_controller import CascadeController, cascade_parameter_vector
from recovery_drake.systems.quadrotor import Quadrotor

G, M = 9.81, 1.64
GAINS = CascadeGains()
PARAMETERS = cascade_parameter_vector(GAINS, M)
RALLY = np.array([0.5, 0.5, 0.5, 0, 0, 0])


def _hover_state():
    x = np.zeros(12)
    x[6:9] = RALLY[:3]
    return x


def test_hover_is_an_equilibrium():
    u = cascade_control_law(_hover_state(), RALLY, PARAMETERS, 1.0)
    np.testing.assert_allclose(u, [M * G, 0, 0, 0], atol=1e-12)


def test_eq13_makes_vertical_acceleration_u_z():
    """With eq (13b) the tilt is compensated: zddot = u_z of eq (13a)."""
    x = _hover_state()
    x[0:2] = [0.3, -0.2]
    x[8], x[11] = 1.5, 0.4
    u = cascade_control_law(x, RALLY, PARAMETERS, 1.0)
    u_z = GAINS.K_z[0] * (0.5 - 1.5) + GAINS.K_z[1] * (0 - 0.4)
    zddot = G - np.cos(0.3) * np.cos(-0.2) * u[0] / M
    assert zddot == pytest.approx(u_z)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_desired_attitude_realises_eq14(sign):
    """eqs (15a-b) invert eqs (14b-c): the commanded tilt gives u_xd, u_yd."""
    x = _hover_state()
    x[6:8] = [0.9, 0.2]
    u_xd = sign * (GAINS.K_xy[0] * (0.5 - 0.9))
    u_yd = sign * (GAINS.K_xy[0] * (0.5 - 0.2))
    phi_d = np.arcsin(-u_yd)
    theta_d = np.arcsin(u_xd / np.cos(phi_d))
    # At zero attitude and rates tau = K_tau * angle error: read the angles back.
    u = cascade_control_law(x, RALLY, PARAMETERS, sign)
    assert u[1] / GAINS.K_tau_roll[0] == pytest.approx(phi_d)
    assert u[2] / GAINS.K_tau_pitch[0] == pytest.approx(theta_d)
    assert np.cos(phi_d) * np.sin(theta_d) == pytest.approx(u_xd)  # eq (14b), psi = 0
    assert -np.sin(phi_d) == pytest.approx(u_yd)  # eq (14c)


def test_guards_keep_the_law_finite():
    x = _hover_state()
    x[0] = 1.55  # nearly on its side: cos(phi) cos(theta) = 0.02 < 0.1
    u = cascade_control_law(x, RALLY, PARAMETERS, 1.0)
    u_z = 0.0
    assert u[0] == pytest.approx(M * (G - u_z) / GAINS.min_cos_tilt)
    far = _hover_state()
    far[6] = 100.0  # huge horizontal error: asin argument clipped
    u = cascade_control_law(far, RALLY, PARAMETERS, 1.0)
    assert np.all(np.isfinite(u))
    assert u[2] / GAINS.K_tau_pitch[0] == pytest.approx(-np.pi / 2)
    below = _hover_state()
    below[8] = -50.0  # far above the rally point: thrust is floored at zero
    assert cascade_control_law(below, RALLY, PARAMETERS, 1.0)[0] == 0.0


def _closed_loop_eigenvalues(plant_model, controller_model):
    builder = DiagramBuilder()
    quadrotor = builder.AddSystem(Quadrotor(horizontal_model=plant_model))
    controller = builder.AddSystem(CascadeController(horizontal_model=controller_model))
    rally = builder.AddSystem(ConstantVectorSource(RALLY))
    builder.Connect(quadrotor.get_output_port(0), controller.get_input_port(0))
    builder.Connect(rally.get_output_port(), controller.get_input_port(1))
    builder.Connect(controller.get_output_port(0), quadrotor.get_input_port(0))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    quadrotor.GetMyMutableContextFromRoot(context).SetContinuousState(_hover_state())
    linear = Linearize(
        diagram,
        context,
        input_port_index=InputPortSelection.kNoInput,
        output_port_index=OutputPortSelection.kNoOutput,
    )
    return np.linalg.eigvals(linear.A())


@pytest.mark.parametrize("model", ["as_printed", "rigid_body"])
def test_closed_loop_hover_is_stable(model):
    assert np.max(_closed_loop_eigenvalues(model, model).real) < -0.5
    # The wrong pairing of model and sign is unstable: that is what the sign is for.
    other = "rigid_body" if model == "as_printed" else "as_printed"
    assert np.max(_closed_loop_eigenvalues(model, other).real) > 0.1


def test_the_pitch_command_is_continuous_when_the_desired_roll_saturates():
    """Eq (15b) divides by cos(phi_d), zero once eq (15a) saturates at 90 deg:
    its floor at min_cos_tilt keeps theta_d, and the pitch torque, continuous
    as the x command changes sign (it jumped by 2 x 90 deg: a 30 m/s gust on a
    released quadrotor chattered at +-20 N m)."""
    x = _hover_state()
    x[10] = 30.0  # a y velocity far beyond what a 90 deg roll can answer
    torques = []
    for vx in np.linspace(-1e-3, 1e-3, 21):
        x[9] = vx
        torques.append(cascade_control_law(x, RALLY, PARAMETERS, 1.0)[2])
    # Through zero, the pitch torque moves by a little, not by K_pitch_p x pi.
    assert np.abs(np.diff(torques)).max() < 0.1
    assert abs(torques[-1] - torques[0]) < 1.0
