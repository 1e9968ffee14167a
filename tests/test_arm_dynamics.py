"""Appendix 2 (eq 8) and eq 12 in closed form against Drake's MultibodyPlant."""

import math

import numpy as np
import pytest
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.controllers import JointStiffnessController

from recovery_drake.model import frames
from recovery_drake.systems.arm_plant import MakeArmPlant, link_lengths_from_plant
from tests.oracles import arm_closed_form as acf

NUM_SAMPLES = 20
RTOL = 1e-9
ATOL = 1e-12
EFFORT_LIMIT_NM = 150.0

# X_NA of each mount.  "upright" is the paper's ENU arm, Rx(180 deg) in N (then
# X_WA = Rz(90 deg): z_A up); "upright_world_aligned" is X_WA = identity.
MOUNTS = {
    "hanging": RigidTransform(),
    "upright": RigidTransform(RotationMatrix.MakeXRotation(math.pi)),
    "upright_world_aligned": frames.X_WN.inverse(),
}
EXPECTED_SIGN = {"hanging": -1.0, "upright": 1.0, "upright_world_aligned": 1.0}


@pytest.fixture(scope="module")
def params():
    return acf.arm_parameters_from_geometry()


@pytest.fixture(scope="module", params=sorted(MOUNTS))
def mount(request):
    """(name, plant, context, gravity_sign) for one mount."""
    name = request.param
    plant = MakeArmPlant(MOUNTS[name])
    return name, plant, plant.CreateDefaultContext(), acf.gravity_sign_for_mount(MOUNTS[name])


def _samples(seed=7):
    rng = np.random.default_rng(seed)
    for _ in range(NUM_SAMPLES):
        yield rng.uniform(-math.pi, math.pi, 3), rng.uniform(-3.0, 3.0, 3)


def _set_state(plant, context, q, v):
    plant.SetPositions(context, q)
    plant.SetVelocities(context, v)


def test_geometry_arithmetic(params):
    """The numbers written in arm_parameters_from_geometry's docstring."""
    assert params.m1 == pytest.approx(2700 * math.pi * 0.03**2 * 0.5, rel=1e-15)
    assert params.m1 == pytest.approx(3.817035, abs=5e-7)
    assert params.I1zz == pytest.approx(0.001717666, abs=5e-10)
    assert params.I1xx == params.I1yy == pytest.approx(0.080380397, abs=5e-10)
    for m, Ixx, Iyy, Izz in (
        (params.m2, params.I2xx, params.I2yy, params.I2zz),
        (params.m3, params.I3xx, params.I3yy, params.I3zz),
    ):
        assert m == pytest.approx(3.375, rel=1e-15)
        assert Ixx == pytest.approx(0.00140625, rel=1e-14)
        assert Iyy == Izz == pytest.approx(0.071015625, rel=1e-14)
    assert (params.r2com, params.r3com) == (0.25, 0.25)
    assert params.g == frames.GRAVITY_M_PER_S2


def test_urdf_mass_properties_match_geometry(params):
    plant = MakeArmPlant()
    context = plant.CreateDefaultContext()
    expected = {
        "link1": (params.m1, [0, 0, params.l1 / 2], [params.I1xx, params.I1yy, params.I1zz]),
        "link2": (params.m2, [params.r2com, 0, 0], [params.I2xx, params.I2yy, params.I2zz]),
        "link3": (params.m3, [params.r3com, 0, 0], [params.I3xx, params.I3yy, params.I3zz]),
    }
    for name, (mass, p_BoBcm, moments) in expected.items():
        body = plant.GetBodyByName(name)
        assert body.default_mass() == pytest.approx(mass, rel=1e-12)
        for spatial in (
            body.default_spatial_inertia(),
            body.CalcSpatialInertiaInBodyFrame(context),
        ):
            np.testing.assert_allclose(spatial.get_com(), p_BoBcm, atol=1e-15)
            about_com = spatial.Shift(spatial.get_com()).CalcRotationalInertia()
            # The URDF prints the inertias to 9-10 significant digits.
            np.testing.assert_allclose(
                about_com.CopyToFullMatrix3(), np.diag(moments), rtol=1e-8, atol=1e-15
            )
    assert link_lengths_from_plant(plant) == (params.l1, params.l2, params.l3)


def test_gravity_sign_for_mount():
    for name, X_NA in MOUNTS.items():
        assert acf.gravity_sign_for_mount(X_NA) == EXPECTED_SIGN[name]
    np.testing.assert_allclose(
        frames.X_WA_from_mount(MOUNTS["upright_world_aligned"]).GetAsMatrix4(), np.eye(4)
    )
    with pytest.raises(ValueError, match="not along z_A"):
        acf.gravity_sign_for_mount(RigidTransform(RotationMatrix.MakeXRotation(math.pi / 2)))


def test_mass_matrix_matches_plant(params, mount):
    _, plant, context, _ = mount
    for q, v in _samples():
        _set_state(plant, context, q, v)
        np.testing.assert_allclose(
            acf.mass_matrix(q, params), plant.CalcMassMatrix(context), rtol=RTOL, atol=ATOL
        )


def test_coriolis_vector_matches_bias_term(params, mount):
    _, plant, context, _ = mount
    for q, v in _samples():
        _set_state(plant, context, q, v)
        np.testing.assert_allclose(
            acf.coriolis_vector(q, v, params), plant.CalcBiasTerm(context), rtol=RTOL, atol=ATOL
        )


def test_gravity_vector_matches_plant(params, mount):
    _, plant, context, sign = mount
    largest = 0.0
    for q, v in _samples():
        _set_state(plant, context, q, v)
        tau_g = plant.CalcGravityGeneralizedForces(context)
        np.testing.assert_allclose(
            acf.gravity_vector(q, params, sign), -tau_g, rtol=RTOL, atol=ATOL
        )
        largest = max(largest, np.abs(tau_g).max())
    assert largest > 10.0  # N m: the samples load the joints, the comparison is not trivial


def test_forward_dynamics_matches_plant(params, mount):
    """Eq (8) as a whole: qddot under random torques within the effort limit."""
    _, plant, context, sign = mount
    rng = np.random.default_rng(11)
    for q, v in _samples():
        tau = rng.uniform(-EFFORT_LIMIT_NM, EFFORT_LIMIT_NM, 3)
        _set_state(plant, context, q, v)
        plant.get_actuation_input_port().FixValue(context, tau)
        vdot = plant.EvalTimeDerivatives(context).CopyToVector()[3:]
        np.testing.assert_allclose(
            acf.forward_dynamics(q, v, tau, params, sign), vdot, rtol=1e-8, atol=1e-10
        )
        np.testing.assert_allclose(
            acf.inverse_dynamics(q, v, vdot, params, sign), tau, rtol=1e-8, atol=1e-9
        )


def test_mass_matrix_partials_match_autodiff(params):
    for q, _ in _samples():
        M = acf.mass_matrix(InitializeAutoDiff(q).flatten(), params)
        gradients = np.array([[M[i, j].derivatives() for j in range(3)] for i in range(3)])
        for k, dM_dqk in enumerate(acf.mass_matrix_partials(q, params)):
            np.testing.assert_allclose(dM_dqk, gradients[:, :, k], rtol=1e-12, atol=1e-14)


def test_eq12_is_the_plants_gravity_compensation(params):
    """Eq (12) is the upright arm's compensation and minus the hanging arm's."""
    for name, expected_ratio in (("upright", 1.0), ("hanging", -1.0)):
        plant = MakeArmPlant(MOUNTS[name])
        context = plant.CreateDefaultContext()
        # The compensation the recovery diagram applies (eq 11 with zero gains).
        controller = JointStiffnessController(plant, np.zeros(3), np.zeros(3))
        controller_context = controller.CreateDefaultContext()
        largest = 0.0
        for q, v in _samples():
            _set_state(plant, context, q, v)
            compensation = -plant.CalcGravityGeneralizedForces(context)
            state = np.concatenate([q, v])
            controller.get_input_port_estimated_state().FixValue(controller_context, state)
            controller.get_input_port_desired_state().FixValue(controller_context, state)
            applied = controller.get_output_port_actuation().Eval(controller_context)
            np.testing.assert_allclose(applied, compensation, rtol=RTOL, atol=ATOL)
            eq12 = acf.gravity_compensation_eq12(q, params)
            np.testing.assert_allclose(eq12, expected_ratio * compensation, rtol=RTOL, atol=ATOL)
            largest = max(largest, np.abs(eq12 - compensation).max())
        # The hanging arm's compensation is -eq 12: eq 12 as printed is 2 |G| off.
        assert (largest > 10.0) == (name == "hanging")


# --- Appendix 2 as printed: each flagged term differs from the plant. ---


def test_printed_m11_differs_from_plant_by_corrections_1_and_2(params):
    plant = MakeArmPlant()
    context = plant.CreateDefaultContext()
    differences = []
    for q, v in _samples():
        _set_state(plant, context, q, v)
        M_plant = plant.CalcMassMatrix(context)
        M_printed = acf.mass_matrix_as_printed(q, params)
        # Correction 1 (I3yy outside the /2) and 2 (signs of I3yy, m3 r3com^2).
        expected = params.I3yy / 2 - (params.I3yy + params.m3 * params.r3com**2) * math.cos(
            2 * q[1] + 2 * q[2]
        )
        np.testing.assert_allclose(M_printed[0, 0] - M_plant[0, 0], expected, rtol=1e-8, atol=1e-12)
        differences.append(abs(M_printed[0, 0] - M_plant[0, 0]) / M_plant[0, 0])
        # m12 .. m33 as printed are right.
        M_printed[0, 0] = M_plant[0, 0]
        np.testing.assert_allclose(M_printed, M_plant, rtol=RTOL, atol=ATOL)
    assert max(differences) > 0.1  # over 10 % of m11 somewhere


def test_printed_coriolis_differs_from_plant_by_corrections_3_and_4(params):
    plant = MakeArmPlant()
    context = plant.CreateDefaultContext()
    b = params.l2 * params.m3 * params.r3com
    largest = np.zeros(3)
    for q, v in _samples():
        _set_state(plant, context, q, v)
        Cv = plant.CalcBiasTerm(context)
        difference = acf.coriolis_vector_as_printed(q, v, params) - Cv
        expected = np.array(
            [
                -v[0] * b * (v[1] - v[2]) * math.sin(2 * q[1] + q[2]),  # correction 3
                -params.I3yy * v[0] ** 2 * math.sin(2 * q[1] + 2 * q[2]),  # correction 4
                0.0,  # C3 is printed correctly
            ]
        )
        np.testing.assert_allclose(difference, expected, rtol=1e-8, atol=1e-12)
        largest = np.maximum(largest, np.abs(difference) / max(np.abs(Cv).max(), 1e-3))
    assert largest[0] > 0.05 and largest[1] > 0.05
    assert largest[2] < 1e-12


def test_printed_gravity_is_the_hanging_arms(params):
    """Correction 5: printed G is right for the hanging arm, -G for the upright."""
    hanging = MakeArmPlant(MOUNTS["hanging"])
    upright = MakeArmPlant(MOUNTS["upright"])
    hanging_context = hanging.CreateDefaultContext()
    upright_context = upright.CreateDefaultContext()
    largest = 0.0
    for q, v in _samples():
        _set_state(hanging, hanging_context, q, v)
        _set_state(upright, upright_context, q, v)
        printed = acf.gravity_vector_as_printed(q, params)
        G_hanging = -hanging.CalcGravityGeneralizedForces(hanging_context)
        G_upright = -upright.CalcGravityGeneralizedForces(upright_context)
        np.testing.assert_allclose(printed, G_hanging, rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(printed, -acf.gravity_compensation_eq12(q, params), rtol=RTOL)
        largest = max(largest, np.abs(printed - G_upright).max())
    assert largest > 10.0  # N m: the printed sign is far off for the ENU arm


# --- Effort limits ---


def test_urdf_effort_limits():
    plant = MakeArmPlant()
    for index in plant.GetJointActuatorIndices():
        assert plant.get_joint_actuator(index).effort_limit() == EFFORT_LIMIT_NM


def test_plant_saturates_actuation_at_effort_limit():
    plant = MakeArmPlant()
    context = plant.CreateDefaultContext()
    _set_state(plant, context, np.array([0.2, 0.3, -0.4]), np.array([0.1, -0.2, 0.3]))
    port = plant.get_actuation_input_port()

    def derivatives(tau1):
        port.FixValue(context, np.array([tau1, 0.0, 0.0]))
        return plant.EvalTimeDerivatives(context).CopyToVector()

    for sign in (1.0, -1.0):
        at_limit = derivatives(sign * EFFORT_LIMIT_NM)
        np.testing.assert_array_equal(derivatives(sign * 1000.0), at_limit)
        assert np.abs(derivatives(sign * 100.0) - at_limit).max() > 1.0
        assert plant.get_net_actuation_output_port().Eval(context)[0] == sign * 100.0
        derivatives(sign * 1000.0)
        assert plant.get_net_actuation_output_port().Eval(context)[0] == sign * EFFORT_LIMIT_NM
