"""Where the paper's gains come from, and how much margin they leave.

Built on the linearisations of ``recovery_drake.linearization`` (Drake's
Linearize of the package's own systems); nothing here re-types an equation of
the paper.

- **Modes** (classify_modes): the closed-loop eigenvalues, each with its
  damping ratio, natural frequency and time constant, assigned to the loop
  whose states carry most of its participation factor.
- **Loop models** (quadrotor_design_models, arm_design_models): each gain set
  of section 4.1 acts as a PD on a two-state loop.  Its model ``(A, B)`` is
  read from the linearised plant, and its input scale from the linearised
  controller, so that the controller's block of the closed loop is exactly
  ``A - B K`` with K the printed gains.  The horizontal loop's model assumes
  the attitude follows its command at once (time-scale separation): the
  plant's tilt-to-acceleration gain (``A[vx, theta]`` = +-g) times the outer
  law's command-to-tilt map from the controller's Jacobian.
- **Inverse LQR** (inverse_lqr): K is the LQR gain of ``(A, B)`` for a
  diagonal Q and R = 1 exactly when some symmetric P solves the linear
  conditions ``B^T P = K`` and ``A^T P + P A - K^T K + Q = 0`` with Q >= 0;
  they are solved by least squares, and the weights found are confirmed with
  Drake's ``LinearQuadraticRegulator``.  (A scalar R only scales Q, so R = 1
  loses nothing.)
- **Margins** (break_loop, loop_margins): each loop is broken at its plant
  input with every other loop closed ("loop at a time"), the loop transfer
  ``L(s) = c (sI - A)^-1 b`` evaluated on the imaginary axis, and the gain,
  phase and delay margins read off; ``simulate_delayed_loop`` confirms a delay
  margin in the time domain with Drake's DiscreteTimeDelay.
- **Sweep** (gain_sweep): the closed-loop eigenvalues as one gain set is
  scaled, and the scales at which the loop loses stability.
"""

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import LinearQuadraticRegulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import DiscreteTimeDelay, LinearSystem, LogVectorOutput

from recovery_drake.analysis.linearization import (
    ARM_INPUT_NAMES,
    ARM_STATE_NAMES,
    GAIN_SETS,
    QUADROTOR_INPUT_NAMES,
    QUADROTOR_STATE_NAMES,
    ArmOperatingPoint,
    LinearModel,
    arm_closed_loop,
    arm_controller_jacobian,
    find_quadrotor_equilibrium,
    quadrotor_closed_loop,
    scaled_scenario,
)
from recovery_drake.scenario import ArmGains, CascadeGains, Scenario

# The paper prints its gains to 4 decimals (3.1623, 0.4195, 12.2474, ...).
PRINTED_DECIMALS = 4

# The states of each loop of the quadrotor, and of each arm joint.
QUADROTOR_LOOP_STATES = {
    "altitude": ("z", "vz"),
    "x": ("x", "vx"),
    "y": ("y", "vy"),
    "roll": ("phi", "p"),
    "pitch": ("theta", "q"),
    "yaw": ("psi", "r"),
}
ARM_LOOP_STATES = {
    "joint1": ("q1", "w1"),
    "joint2": ("q2", "w2"),
    "joint3": ("q3", "w3"),
}
# The loops broken at a physical plant input, and that input.
QUADROTOR_CHANNEL_LOOPS = {"altitude": "F", "roll": "tau_x", "pitch": "tau_y", "yaw": "tau_z"}
# The outer (position) loops: their law reads these states.
_TRANSLATIONAL_STATES = ("x", "y", "z", "vx", "vy", "vz")
_ANGLE_STATES = ("phi", "theta", "psi")
# The quadrotor loop that each cascade gain set drives.
GAIN_SET_LOOPS = {
    "K_z": "altitude",
    "K_xy": "x",
    "K_tau_roll": "roll",
    "K_tau_pitch": "pitch",
    "K_tau_yaw": "yaw",
}
DEFAULT_SWEEP_SCALES = np.logspace(-1.0, 1.0, 41)

_EXACT_RESIDUAL = 1e-9
_COUPLING_TOLERANCE = 1e-12


def _index(names, name) -> int:
    return tuple(names).index(name)


# ---- modes ------------------------------------------------------------------


@dataclass
class Mode:
    """One closed-loop eigenvalue and the loop it mostly belongs to."""

    eigenvalue: complex
    loop: str
    participation: dict  # loop -> share of the participation factor (sums to 1)

    @property
    def natural_frequency_rad_s(self) -> float:
        return abs(self.eigenvalue)

    @property
    def damping_ratio(self) -> float:
        """``-Re / |lambda|``: 1 for a real stable pole, NaN at the origin."""
        magnitude = abs(self.eigenvalue)
        return -self.eigenvalue.real / magnitude if magnitude > 0 else math.nan

    @property
    def time_constant_s(self) -> float:
        """``-1 / Re``: how fast the mode decays (inf if it does not)."""
        return -1.0 / self.eigenvalue.real if self.eigenvalue.real < 0 else math.inf


def _coupled_blocks(A: np.ndarray) -> list:
    """Index sets of the uncoupled diagonal blocks of A (after a permutation)."""
    n = len(A)
    coupled = np.abs(A) + np.abs(A.T) > _COUPLING_TOLERANCE * max(1.0, np.max(np.abs(A)))
    parent = list(range(n))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in zip(*np.nonzero(coupled), strict=True):
        parent[root(i)] = root(j)
    blocks = {}
    for i in range(n):
        blocks.setdefault(root(i), []).append(i)
    return sorted(blocks.values())


def classify_modes(A: np.ndarray, state_names, loop_states: dict) -> list:
    """The eigenvalues of A, each assigned to a loop by participation factors.

    The participation of state i in mode k is ``|W[k, i] V[i, k]|`` (V the
    right eigenvectors, W = V^-1 the left ones).  A is first split into its
    uncoupled blocks, so that equal eigenvalues of two separate loops (x and
    y at hover) are not mixed by an arbitrary basis of their eigenspace.

    Args:
        A: a closed-loop matrix.
        state_names: the names of A's states.
        loop_states: loop name -> the names of its states (covering all).

    Returns:
        The modes, ordered by loop (as in loop_states) then by real part.
    """
    loop_of_state = {
        _index(state_names, name): loop for loop, names in loop_states.items() for name in names
    }
    modes = []
    for block in _coupled_blocks(A):
        values, vectors = np.linalg.eig(A[np.ix_(block, block)])
        left = np.linalg.inv(vectors)
        for k, value in enumerate(values):
            weights = np.abs(left[k, :] * vectors[:, k])
            weights = weights / weights.sum()
            shares = {}
            for position, state in enumerate(block):
                loop = loop_of_state[state]
                shares[loop] = shares.get(loop, 0.0) + float(weights[position])
            modes.append(Mode(complex(value), max(shares, key=shares.get), shares))
    order = list(loop_states)
    return sorted(modes, key=lambda m: (order.index(m.loop), m.eigenvalue.real, m.eigenvalue.imag))


# ---- loop models and inverse LQR --------------------------------------------


@dataclass
class LoopModel:
    """A loop's linear model ``x' = A x + B u`` with the paper's gains ``u = -K x``."""

    gain_set: str
    loop: str
    name: str  # which model, in words
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    # How far the package's closed loop is from A - B K (0 for a model read
    # from the package; None for a comparison model not read from it).
    fit_residual: float | None = None

    def broken_loop(self) -> "BrokenLoop":
        """The design model's loop, broken at its input u."""
        return BrokenLoop(
            name=self.loop,
            broken_at=f"the input of the {self.name} model",
            A=self.A,
            b=self.B[:, 0],
            c=self.K[0],
        )


def _pd_loop_model(gain_set, loop, name, A_loop, b_plant, feedback, gains) -> LoopModel:
    """The model whose ``A - B K`` equals ``A_loop + b_plant feedback``, K = gains.

    ``feedback`` is the package's feedback row on the loop's two states; it
    must be proportional to the printed gains, ``feedback = -scale K``; then
    ``B = scale b_plant``.
    """
    K = np.asarray(gains, float)
    scale = -float(feedback @ K) / float(K @ K)
    residual = float(np.linalg.norm(feedback + scale * K) / max(np.linalg.norm(feedback), 1e-300))
    return LoopModel(
        gain_set=gain_set,
        loop=loop,
        name=name,
        A=np.array(A_loop, float),
        B=(scale * np.asarray(b_plant, float)).reshape(2, 1),
        K=K.reshape(1, 2),
        fit_residual=residual,
    )


def _unit_input_model(model: LoopModel) -> LoopModel:
    return LoopModel(
        gain_set=model.gain_set,
        loop=model.loop,
        name="unit-input double integrator (B = [0, 1])",
        A=model.A,
        B=np.array([[0.0], [1.0]]),
        K=model.K,
    )


def outer_loop_channel(D: np.ndarray, state: str) -> int:
    """The torque channel through which the position ``state`` is fed back."""
    column = _index(QUADROTOR_STATE_NAMES, state)
    torques = [_index(QUADROTOR_INPUT_NAMES, name) for name in ("tau_x", "tau_y", "tau_z")]
    return max(torques, key=lambda channel: abs(D[channel, column]))


def quadrotor_design_models(open_loop: LinearModel, D: np.ndarray, gains: CascadeGains) -> dict:
    """Each cascade gain set's loop model: the package's, then a comparison model.

    Args:
        open_loop: the quadrotor plant linearised at the operating point.
        D: the cascade controller's Jacobian there (cascade_controller_jacobian).
        gains: the gains whose K the models carry.

    Returns:
        gain set -> [LoopModel, ...]; the first is read from the package, the
        second (where it differs) is the unit-input double integrator
        ``B = [0, 1]`` for comparison.
    """
    names = QUADROTOR_STATE_NAMES
    A, B = open_loop.A, open_loop.B
    models = {}
    for gain_set, loop in GAIN_SET_LOOPS.items():
        states = [_index(names, s) for s in QUADROTOR_LOOP_STATES[loop]]
        K = getattr(gains, gain_set)
        if loop in QUADROTOR_CHANNEL_LOOPS:
            channel = _index(QUADROTOR_INPUT_NAMES, QUADROTOR_CHANNEL_LOOPS[loop])
            if loop == "altitude":
                name = "linearised plant, input u_z (eq 13b makes it the vertical acceleration)"
            else:
                name = f"linearised plant, input {QUADROTOR_INPUT_NAMES[channel]}"
            model = _pd_loop_model(
                gain_set,
                loop,
                name,
                A[np.ix_(states, states)],
                B[states, channel],
                D[channel, states],
                K,
            )
        else:
            channel = outer_loop_channel(D, QUADROTOR_LOOP_STATES[loop][0])
            angles = [_index(names, s) for s in _ANGLE_STATES]
            angle = max(angles, key=lambda i: abs(D[channel, i]))
            inner_gain = -D[channel, angle]
            model = _pd_loop_model(
                gain_set,
                loop,
                f"attitude-instantaneous outer loop, input u_xd (A[vx, {names[angle]}] = "
                f"{A[states[1], angle]:.4g})",
                A[np.ix_(states, states)],
                A[states, angle],
                D[channel, states] / inner_gain,
                K,
            )
        alternative = _unit_input_model(model)
        same = np.allclose(alternative.B, model.B, rtol=1e-12, atol=1e-12)
        models[gain_set] = [model] if same else [model, alternative]
    return models


def arm_design_models(
    scenario: Scenario, open_loop: LinearModel, operating_point: ArmOperatingPoint
) -> dict:
    """The arm's loop models, with the gravity compensation closed.

    The joint-space model is the arm plant linearised at q* closed with the
    gravity compensation alone (eq 11 with Kp = Kd = 0), whose linearisation
    cancels the plant's gravity stiffness: ``A = [[0, I], [0, 0]]``,
    ``B = [0; M(q*)^-1]``.

    Returns:
        ``{"coupled": LoopModel (6 states, 3 inputs), "joint1".. "joint3":
        LoopModel (each joint alone, input its torque, B its diagonal entry
        of M^-1)}``.
    """
    zero = ArmGains(kp=[0.0] * 3, kd=[0.0] * 3)
    D_gravity = arm_controller_jacobian(scenario, operating_point, gains=zero)
    D = arm_controller_jacobian(scenario, operating_point)
    A = open_loop.A + open_loop.B @ D_gravity
    K = np.hstack([np.diag(scenario.arm_gains.kp), np.diag(scenario.arm_gains.kd)])
    models = {
        "coupled": LoopModel(
            gain_set="K_arm",
            loop="arm",
            name="coupled joint-space model, B = [0; M(q*)^-1]",
            A=A,
            B=open_loop.B,
            K=K,
            fit_residual=float(np.linalg.norm(-(D - D_gravity) - K) / np.linalg.norm(K)),
        )
    }
    for i, loop in enumerate(ARM_LOOP_STATES):
        states = [_index(ARM_STATE_NAMES, s) for s in ARM_LOOP_STATES[loop]]
        models[loop] = LoopModel(
            gain_set="K_arm",
            loop=loop,
            name=f"joint {i + 1} alone, B = [0, (M^-1)_{i + 1}{i + 1}]",
            A=A[np.ix_(states, states)],
            B=open_loop.B[states, i].reshape(2, 1),
            K=np.array([[scenario.arm_gains.kp[i], scenario.arm_gains.kd[i]]]),
        )
    return models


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


def _lqr_gain(A, B, Q_diagonal) -> np.ndarray:
    K, _ = LinearQuadraticRegulator(A, B, np.diag(Q_diagonal), np.eye(B.shape[1]))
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
    damping = min(Mode(complex(v), "", {}).damping_ratio for v in np.linalg.eigvals(A - B @ K))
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
    Q, digits = q_fit, None
    for candidate_digits in range(1, 16):
        candidate = _round_significant(q_fit, candidate_digits)
        if np.max(np.abs(_lqr_gain(A, B, candidate) - K)) <= tolerance:
            Q, digits = candidate, candidate_digits
            break
    gains = _lqr_gain(A, B, Q)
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


# ---- margins ----------------------------------------------------------------


@dataclass
class BrokenLoop:
    """A loop cut open: ``L(s) = c (sI - A)^-1 b``; closed, ``x' = (A - b c) x``."""

    name: str
    broken_at: str
    A: np.ndarray  # the system with the cut path removed
    b: np.ndarray  # where the cut signal enters
    c: np.ndarray  # the cut feedback path (its sign makes it negative feedback)

    def frequency_response(self, frequencies_rad_s) -> np.ndarray:
        """``L(j w)`` at each frequency."""
        w = np.atleast_1d(np.asarray(frequencies_rad_s, float))
        n = len(self.b)
        matrices = 1j * w[:, None, None] * np.eye(n) - self.A
        columns = np.linalg.solve(matrices, np.broadcast_to(self.b, (len(w), n))[..., None])
        return columns[..., 0] @ self.c

    def closed_loop_matrix(self, gain: float = 1.0) -> np.ndarray:
        """The closed loop with the loop gain multiplied by ``gain``."""
        return self.A - gain * np.outer(self.b, self.c)


def break_loop(
    open_loop: LinearModel, D: np.ndarray, channel: int, columns, name: str, broken_at: str
) -> BrokenLoop:
    """Cuts the feedback ``D[channel, columns]`` out of ``A + B D``.

    Args:
        open_loop: the plant (A, B) at the operating point.
        D: the static controller's Jacobian ``du/dx``.
        channel: the plant input the cut path drives.
        columns: the state indices of the cut path (all, for the whole channel).
        name, broken_at: labels.
    """
    path = np.zeros(D.shape[1])
    path[list(columns)] = D[channel, list(columns)]
    b = open_loop.B[:, channel]
    closed = open_loop.A + open_loop.B @ D
    return BrokenLoop(name, broken_at, closed - np.outer(b, path), b.copy(), -path)


def quadrotor_broken_loops(open_loop: LinearModel, D: np.ndarray) -> list:
    """The six quadrotor loops, each broken with the others closed.

    Altitude, roll, pitch and yaw are broken at their plant input (F,
    tau_x, tau_y, tau_z: the whole channel, so roll and pitch include the
    position path through them).  x and y are broken where the outer
    (position) law's command enters the torque channel, with the attitude
    loop closed: that is the input of the outer loop's plant, the
    attitude-stabilised vehicle.
    """
    every_state = range(len(QUADROTOR_STATE_NAMES))
    translational = [_index(QUADROTOR_STATE_NAMES, s) for s in _TRANSLATIONAL_STATES]
    loops = []
    for loop in QUADROTOR_LOOP_STATES:
        if loop in QUADROTOR_CHANNEL_LOOPS:
            input_name = QUADROTOR_CHANNEL_LOOPS[loop]
            channel = _index(QUADROTOR_INPUT_NAMES, input_name)
            loops.append(
                break_loop(open_loop, D, channel, every_state, loop, f"plant input {input_name}")
            )
        else:
            channel = outer_loop_channel(D, QUADROTOR_LOOP_STATES[loop][0])
            broken_at = (
                f"the position command into {QUADROTOR_INPUT_NAMES[channel]} "
                "(outer-loop plant input), attitude loop closed"
            )
            loops.append(break_loop(open_loop, D, channel, translational, loop, broken_at))
    return loops


def arm_broken_loops(open_loop: LinearModel, D: np.ndarray) -> list:
    """Each arm joint's loop broken at its torque, the other joints closed."""
    every_state = range(len(ARM_STATE_NAMES))
    return [
        break_loop(open_loop, D, i, every_state, loop, f"plant input {ARM_INPUT_NAMES[i]}")
        for i, loop in enumerate(ARM_LOOP_STATES)
    ]


@dataclass
class Margins:
    """Classical margins of a broken loop (inf where a crossing never happens)."""

    closed_loop_stable: bool
    gain_margin: float  # the factor by which the loop gain may grow (inf: any)
    gain_margin_lower: float  # the factor to which it may shrink (0: any)
    phase_margin_deg: float
    crossover_rad_s: float  # the gain crossover of the phase margin
    delay_margin_s: float  # the largest input delay the closed loop tolerates
    gain_crossovers_rad_s: list = field(default_factory=list)
    phase_crossovers_rad_s: list = field(default_factory=list)

    @property
    def gain_margin_db(self) -> float:
        return 20 * math.log10(self.gain_margin) if math.isfinite(self.gain_margin) else math.inf


def default_frequencies(loop: BrokenLoop) -> np.ndarray:
    """A log grid from well below to well above the loop's dynamics (rad/s)."""
    magnitudes = np.abs(np.linalg.eigvals(loop.closed_loop_matrix()))
    magnitudes = magnitudes[magnitudes > 1e-9]
    low = 1e-3 * (magnitudes.min() if magnitudes.size else 1.0)
    high = 1e3 * (magnitudes.max() if magnitudes.size else 1.0)
    return np.logspace(math.log10(low), math.log10(high), 6000)


def _bisect(function, low: float, high: float, iterations: int = 60) -> float:
    """A root of function between low and high (a sign change), in log frequency."""
    f_low = function(low)
    for _ in range(iterations):
        middle = math.sqrt(low * high)
        f_middle = function(middle)
        if (f_middle > 0) == (f_low > 0):
            low, f_low = middle, f_middle
        else:
            high = middle
    return math.sqrt(low * high)


def loop_margins(loop: BrokenLoop, frequencies_rad_s=None) -> Margins:
    """Gain, phase and delay margins of a broken loop.

    Crossings are found on a log-frequency grid and refined by bisection on
    ``L(jw)`` itself.  The gain margins are the nearest critical gains
    ``1 / |L(jw)|`` at the phase crossovers (``L(jw)`` real and negative)
    above and below 1; the phase margin is the smallest ``180 + angle L`` at
    a gain crossover ``|L(jw)| = 1``; the delay margin is the smallest
    ``PM_i / w_i`` over the gain crossovers: a delay ``tau`` adds the phase lag
    ``w tau`` and no gain.
    """
    w = default_frequencies(loop) if frequencies_rad_s is None else np.asarray(frequencies_rad_s)
    stable = bool(np.max(np.linalg.eigvals(loop.closed_loop_matrix()).real) < 0)

    def L(frequency):
        return complex(loop.frequency_response([frequency])[0])

    response = loop.frequency_response(w)
    log_magnitude = np.log(np.abs(response))
    gain_crossovers = [
        _bisect(lambda f: math.log(abs(L(f))), w[i], w[i + 1])
        for i in np.flatnonzero(np.diff(np.sign(log_magnitude)) != 0)
    ]
    phase_crossovers = [
        _bisect(lambda f: L(f).imag, w[i], w[i + 1])
        for i in np.flatnonzero(np.diff(np.sign(response.imag)) != 0)
    ]
    phase_crossovers = [f for f in phase_crossovers if L(f).real < 0]
    critical = [1.0 / abs(L(f)) for f in phase_crossovers]
    upper = min([k for k in critical if k > 1.0], default=math.inf)
    lower = max([k for k in critical if k < 1.0], default=0.0)
    phase_margin, crossover, delay_margin = math.inf, math.nan, math.inf
    for frequency in gain_crossovers:
        margin = math.degrees(np.angle(-L(frequency)))
        if margin < phase_margin:
            phase_margin, crossover = margin, frequency
        lag = math.radians(margin) % (2 * math.pi)
        delay_margin = min(delay_margin, lag / frequency)
    return Margins(
        closed_loop_stable=stable,
        gain_margin=upper,
        gain_margin_lower=lower,
        phase_margin_deg=phase_margin,
        crossover_rad_s=crossover,
        delay_margin_s=delay_margin if stable else 0.0,
        gain_crossovers_rad_s=gain_crossovers,
        phase_crossovers_rad_s=phase_crossovers,
    )


@dataclass
class DelayedResponse:
    """A simulated broken loop closed through an input delay."""

    delay_s: float
    times: np.ndarray
    output: np.ndarray  # the cut signal c x
    growth_ratio: float  # max |y| over the last quarter / over the third quarter

    @property
    def stable(self) -> bool:
        return self.growth_ratio < 1.0


def simulate_delayed_loop(
    loop: BrokenLoop, delay_s: float, duration_s: float, *, samples_per_delay: int = 100
) -> DelayedResponse:
    """Closes a broken loop through a delay and simulates it with Drake.

    The loop is a ``LinearSystem`` (A, b, -c) fed back through Drake's
    ``DiscreteTimeDelay``: it samples every ``h`` and holds, and delays by
    ``N = samples_per_delay`` samples; a sample-and-hold lags by ``h / 2`` on
    average, so ``h = delay / (N + 1/2)`` makes the mean delay ``delay_s``.
    The run starts from a unit kick in the cut channel's direction ``b``.
    """
    period = delay_s / (samples_per_delay + 0.5)
    builder = DiagramBuilder()
    plant = builder.AddNamedSystem(
        "broken_loop",
        LinearSystem(loop.A, loop.b.reshape(-1, 1), -loop.c.reshape(1, -1), np.zeros((1, 1))),
    )
    delay = builder.AddNamedSystem("delay", DiscreteTimeDelay(period, samples_per_delay, 1))
    builder.Connect(plant.get_output_port(), delay.get_input_port())
    builder.Connect(delay.get_output_port(), plant.get_input_port())
    logger = LogVectorOutput(plant.get_output_port(), builder, publish_period=period)
    diagram = builder.Build()
    diagram.set_name("delayed_loop")
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant.GetMyMutableContextFromRoot(context).SetContinuousState(loop.b / np.linalg.norm(loop.b))
    simulator.AdvanceTo(duration_s)
    log = logger.FindLog(context)
    output = log.data()[0]
    n = len(output)
    growth = float(
        np.max(np.abs(output[3 * n // 4 :])) / np.max(np.abs(output[n // 2 : 3 * n // 4]))
    )
    return DelayedResponse(delay_s, log.sample_times(), output, growth)


def confirm_delay_margin(
    loop: BrokenLoop, margins: Margins, *, fraction: float = 0.03, periods: float = 40.0
) -> tuple:
    """Simulates the loop with delays ``(1 -+ fraction)`` times its delay margin.

    Returns:
        (DelayedResponse just under, DelayedResponse just over); the first
        should decay and the second grow.
    """
    duration = periods * 2 * math.pi / margins.crossover_rad_s
    return tuple(
        simulate_delayed_loop(loop, factor * margins.delay_margin_s, duration)
        for factor in (1.0 - fraction, 1.0 + fraction)
    )


# ---- the gain sweep ---------------------------------------------------------


@dataclass
class GainSweep:
    """Closed-loop eigenvalues as one gain set is scaled (P and D alike)."""

    gain_set: str
    scales: np.ndarray
    eigenvalues: np.ndarray  # (len(scales), n) complex
    stable_at_paper_gains: bool
    lower_limit: float | None  # the scale below 1 where stability is lost (None: not in range)
    upper_limit: float | None  # the scale above 1 where stability is lost (None: not in range)

    @property
    def max_real_part(self) -> np.ndarray:
        return self.eigenvalues.real.max(axis=1)


def closed_loop_at_scale(
    scenario: Scenario,
    gain_set: str,
    scale: float,
    arm_operating_point: ArmOperatingPoint | None = None,
) -> np.ndarray:
    """The closed-loop A with one gain set scaled (quadrotor or arm loop)."""
    scaled = scaled_scenario(scenario, gain_set, scale)
    if gain_set == "K_arm":
        return arm_closed_loop(scaled, arm_operating_point).A
    return quadrotor_closed_loop(scaled, find_quadrotor_equilibrium(scaled)).A


def _boundary(max_real, stable_scale: float, unstable_scale: float) -> float:
    """The scale between two where the largest real part crosses zero (log bisection)."""
    for _ in range(40):
        middle = math.sqrt(stable_scale * unstable_scale)
        if max_real(middle) < 0:
            stable_scale = middle
        else:
            unstable_scale = middle
    return math.sqrt(stable_scale * unstable_scale)


def gain_sweep(
    scenario: Scenario,
    gain_set: str,
    scales=None,
    *,
    arm_operating_point: ArmOperatingPoint | None = None,
) -> GainSweep:
    """Scales one of GAIN_SETS from the paper's and tracks the closed-loop eigenvalues.

    Each scale rebuilds the controller with scaled gains and linearises the
    closed loop again (at its own equilibrium).  The stability limits are the
    scales nearest 1 on either side where the largest real part crosses zero,
    refined by bisection.

    Args:
        scenario: the scenario whose gains are scaled.
        gain_set: one of GAIN_SETS.
        scales: the factors (default DEFAULT_SWEEP_SCALES, 0.1 to 10).
        arm_operating_point: the arm's (for K_arm; arm_equilibrium).
    """
    if gain_set not in GAIN_SETS:
        raise ValueError(f"gain_set must be one of {list(GAIN_SETS)}, got {gain_set!r}")
    scales = np.asarray(DEFAULT_SWEEP_SCALES if scales is None else scales, float)

    def closed(scale):
        return closed_loop_at_scale(scenario, gain_set, scale, arm_operating_point)

    def max_real(scale):
        return float(np.max(np.linalg.eigvals(closed(scale)).real))

    eigenvalues = np.array([np.sort_complex(np.linalg.eigvals(closed(k))) for k in scales])
    stable_at_one = max_real(1.0) < 0
    lower = upper = None
    if stable_at_one:
        unstable = eigenvalues.real.max(axis=1) >= 0
        above = [k for k, bad in zip(scales, unstable, strict=True) if bad and k > 1.0]
        below = [k for k, bad in zip(scales, unstable, strict=True) if bad and k < 1.0]
        if above:
            upper = _boundary(max_real, 1.0, min(above))
        if below:
            lower = _boundary(max_real, 1.0, max(below))
    return GainSweep(gain_set, scales, eigenvalues, stable_at_one, lower, upper)
