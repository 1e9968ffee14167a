"""Where the paper's gains come from: inverse LQR on each gain set's loop model.

K is the LQR gain of ``(A, B)`` for a diagonal Q and R = 1 exactly when some
symmetric P solves the linear conditions ``B^T P = K`` and
``A^T P + P A - K^T K + Q = 0`` with Q >= 0; they are solved by least squares,
and the weights found are confirmed with Drake's ``LinearQuadraticRegulator``.
(A scalar R only scales Q, so R = 1 loses nothing.)
"""

from dataclasses import dataclass

import numpy as np
from pydrake.systems.controllers import LinearQuadraticRegulator

from recovery_drake.analysis.design_models import LoopModel
from recovery_drake.analysis.modes import damping_ratio
from recovery_drake.analysis.operating_point import ArmOperatingPoint

# The paper prints its gains to 4 decimals (3.1623, 0.4195, 12.2474, ...).
PRINTED_DECIMALS = 4

_EXACT_RESIDUAL = 1e-9


@dataclass
class LqrCheck:
    """Whether a loop model's K is an LQR gain for a diagonal Q and R = 1."""

    model: LoopModel
    exact: bool
    Q: np.ndarray | None  # the reported diagonal weights (rounded), or None
    Q_fit: np.ndarray  # the least-squares diagonal of the inverse problem
    inverse_residual: float  # relative residual of the linear LQR conditions
    lqr_gains: np.ndarray | None  # Drake's LQR gain for Q, R = 1 (None if not exact)
    max_gain_error: float | None  # max |K_lqr - K| (None if not exact)
    closed_loop_damping_ratio: float  # the smallest damping ratio of A - B K
    reason: str
    significant_digits: int | None = None  # of the reported Q (None if not exact)

    R: float = 1.0


def _symmetric_basis(n: int) -> list:
    basis = []
    for i in range(n):
        for j in range(i, n):
            E = np.zeros((n, n))
            E[i, j] = E[j, i] = 1.0
            basis.append(E)
    return basis


def _solve_inverse_lqr(A, B, K):
    """Least squares for symmetric P and diagonal Q in the LQR conditions (R = 1)."""
    n, m = B.shape
    basis = _symmetric_basis(n)
    upper = [(i, j) for i in range(n) for j in range(i, n)]
    rows, rhs = [], []
    KtK = K.T @ K
    for i, j in upper:  # A^T P + P A - K^T K + Q = 0
        row = [(A.T @ E + E @ A)[i, j] for E in basis] + [
            float(i == j and k == i) for k in range(n)
        ]
        rows.append(row)
        rhs.append(KtK[i, j])
    for r in range(m):  # B^T P = K
        for c in range(n):
            rows.append([(B.T @ E)[r, c] for E in basis] + [0.0] * n)
            rhs.append(K[r, c])
    M, rhs = np.array(rows), np.array(rhs)
    solution, *_ = np.linalg.lstsq(M, rhs, rcond=None)
    residual = float(np.linalg.norm(M @ solution - rhs) / np.linalg.norm(rhs))
    return solution[len(basis) :], residual


def _lqr_gain(A, B, Q_diagonal):
    """Drake's LQR gain, or None where its Riccati equation has no stabilising
    solution (a weight of zero on a mode, e.g. for gains of 1e-9)."""
    try:
        K, _ = LinearQuadraticRegulator(A, B, np.diag(Q_diagonal), np.eye(B.shape[1]))
    except RuntimeError:
        return None
    return K


def _round_significant(values: np.ndarray, digits: int) -> np.ndarray:
    return np.array([float(f"{v:.{digits}g}") for v in values])


def _is_double_integrator(A: np.ndarray) -> bool:
    return A.shape == (2, 2) and np.allclose(A, [[0.0, 1.0], [0.0, 0.0]], atol=1e-12)


def gain_tolerance(decimals: int = PRINTED_DECIMALS) -> float:
    """Half a unit in the last printed decimal."""
    return 0.5 * 10.0**-decimals * (1 + 1e-9)


def inverse_lqr(model: LoopModel, *, decimals: int = PRINTED_DECIMALS) -> LqrCheck:
    """Finds diagonal Q (R = 1) whose LQR gain for the model is its K, if any.

    Returns:
        The check.  When the weights exist, ``Q`` is the least-squares
        diagonal rounded to the fewest significant digits for which Drake's
        LinearQuadraticRegulator still gives K to ``decimals`` decimals.
    """
    A, B, K = model.A, model.B, model.K
    q_fit, residual = _solve_inverse_lqr(A, B, K)
    damping = min(damping_ratio(complex(v)) for v in np.linalg.eigvals(A - B @ K))
    tolerance = gain_tolerance(decimals)

    def not_exact(reason):
        return LqrCheck(model, False, None, q_fit, residual, None, None, damping, reason)

    if residual > _EXACT_RESIDUAL:
        return not_exact(
            "no symmetric P and diagonal Q satisfy B^T P = K and A^T P + P A - K^T K + Q = 0 "
            f"(least-squares relative residual {residual:.3g})"
        )
    scale = max(1.0, float(np.max(np.abs(q_fit))))
    if np.min(q_fit) < -1e-9 * scale:
        worst = int(np.argmin(q_fit))
        reason = (
            f"the only diagonal Q has q{worst + 1} = {q_fit[worst]:.4g} < 0, "
            "so no positive semidefinite Q gives K"
        )
        if _is_double_integrator(A):
            reason += (
                f": its damping ratio {damping:.4f} is below the 1/sqrt(2) = 0.7071 that "
                "every diagonal-Q LQR of a double integrator gives (q2 = kd^2 - 2 kp / b)"
            )
        return not_exact(reason)
    q_fit = np.maximum(q_fit, 0.0)
    # Unrounded, the fitted Q carries a double's 17 significant digits.
    Q, digits = q_fit, 17
    for candidate_digits in range(1, 16):
        candidate = _round_significant(q_fit, candidate_digits)
        candidate_gains = _lqr_gain(A, B, candidate)
        if candidate_gains is not None and np.max(np.abs(candidate_gains - K)) <= tolerance:
            Q, digits = candidate, candidate_digits
            break
    gains = _lqr_gain(A, B, Q)
    if gains is None:
        return not_exact(
            "Drake's LQR fails for the fitted Q: its Riccati equation has no stabilising "
            "solution (a mode is left unweighted)"
        )
    error = float(np.max(np.abs(gains - K)))
    if error > tolerance:
        return not_exact(
            f"Drake's LQR with the fitted Q gives K to {error:.3g} only, not to {decimals} decimals"
        )
    return LqrCheck(
        model,
        True,
        Q,
        q_fit,
        residual,
        gains,
        error,
        damping,
        f"LQR with Q = diag({', '.join(f'{q:g}' for q in Q)}), R = 1 gives K to "
        f"{decimals} decimals",
        digits,
    )


def lqr_verdict(checks: list) -> str:
    """Which of a gain set's models reproduce its gains, roundest weights first."""
    exact = sorted(
        (check for check in checks if check.exact), key=lambda check: check.significant_digits
    )
    if not exact:
        return "no model reproduces the gains as an LQR gain with diagonal Q and R = 1"

    def describe(check):
        weights = ", ".join(f"{q:g}" for q in check.Q)
        digits = check.significant_digits
        return (
            f"{check.model.name}: Q = diag({weights}) "
            f"({digits} significant digit{'s' if digits > 1 else ''})"
        )

    text = f"reproduced by the {describe(exact[0])}"
    if len(exact) > 1:
        others = "; ".join(describe(check) for check in exact[1:])
        text += f"; also by the {others}, less round, so the first is the likely design model"
    failing = [check.model.name for check in checks if not check.exact]
    if failing:
        text += f"; not by the {', '.join(failing)}"
    return text


def mass_matrix_symmetry_obstruction(mass_matrix: np.ndarray, kd) -> float:
    """``max |M Kd - (M Kd)^T|``: nonzero means K_arm is no scalar-R LQR gain.

    For ``B = [0; M^-1]`` and R = 1 the condition ``B^T P = K`` makes the
    velocity block of P equal ``M Kd``, which must be symmetric: with a
    diagonal Kd that needs ``kd_i = kd_j`` wherever ``M_ij != 0``.
    """
    product = mass_matrix @ np.diag(kd)
    return float(np.max(np.abs(product - product.T)))


@dataclass
class ArmLqrCheck:
    """Whether K_arm is an LQR gain: for the coupled arm, and joint by joint."""

    coupled: LqrCheck
    joints: dict  # "joint1".. -> LqrCheck of that joint alone
    mass_matrix: np.ndarray
    velocity_block_asymmetry: float  # mass_matrix_symmetry_obstruction
    reason: str

    @property
    def exact(self) -> bool:
        return self.coupled.exact


def arm_inverse_lqr(models: dict, operating_point: ArmOperatingPoint, kd) -> ArmLqrCheck:
    """inverse_lqr for the arm's models (arm_design_models), with the reason in words."""
    coupled = inverse_lqr(models["coupled"])
    joints = {name: inverse_lqr(model) for name, model in models.items() if name != "coupled"}
    M = operating_point.mass_matrix
    asymmetry = mass_matrix_symmetry_obstruction(M, kd)
    if coupled.exact:
        reason = coupled.reason
    else:
        product = M @ np.diag(kd)
        i, j = np.unravel_index(np.argmax(np.abs(product - product.T)), M.shape)
        reason = f"not an LQR gain of the coupled arm: {coupled.reason}"
        if asymmetry > 1e-9:
            reason += (
                f"; B^T P = K makes P's velocity block M(q*) Kd, which is not symmetric "
                f"(max |M Kd - (M Kd)^T| = {asymmetry:.4g}: M[{i + 1},{j + 1}] = "
                f"{M[i, j]:.4g} couples joints {i + 1} and {j + 1}, whose kd "
                f"{kd[i]:g} and {kd[j]:g} differ)"
            )
    per_joint = "; ".join(
        f"{name}: Q = diag({', '.join(f'{q:g}' for q in check.Q)})"
        if check.exact
        else f"{name}: none ({check.reason})"
        for name, check in joints.items()
    )
    reason += f". Joint by joint (R = 1): {per_joint}"
    return ArmLqrCheck(coupled, joints, M, asymmetry, reason)
