"""Gain, phase and delay margins of a broken loop, from python-control.

``control.stability_margins(L, returnall=True)`` finds every phase crossover
(``L(jw)`` real and negative, w = 0 included) and every gain crossover
(``|L(jw)| = 1``) as roots of polynomials in w.  From them: the gain margins
are the nearest critical gains ``1 / |L(jw)|`` above and below 1, the phase
margin the smallest one over the gain crossovers, and the delay margin the
smallest ``PM_i / w_i`` (a delay ``tau`` adds the phase lag ``w tau`` and no
gain).  ``analysis/delay.py`` confirms a delay margin in the time domain.
"""

import math
from dataclasses import dataclass, field

import control
import numpy as np

from recovery_drake.analysis.broken_loops import BrokenLoop

# |Re| / |lambda| below which a pole of L counts as on the imaginary axis, and
# the relative distance within which a zero cancels it.
_UNDAMPED = 1e-9
_CANCELLED = 1e-6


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


def loop_margins(loop: BrokenLoop) -> Margins:
    """Gain, phase and delay margins of a broken loop (python-control, module doc)."""
    stable = bool(np.max(np.linalg.eigvals(loop.closed_loop_matrix()).real) < 0)
    # For a loop of 1e7 rad/s (gains of 1e6) python-control's search for the
    # stability margin (the distance to -1, the output discarded here) overflows
    # evaluating its polynomial at the candidate frequencies; the crossovers
    # used here come from np.roots and are unaffected.
    with np.errstate(over="ignore"):
        critical, phase_margins, _, phase_crossovers, gain_crossovers, _ = (
            control.stability_margins(loop.state_space(), returnall=True)
        )
    upper = min((float(k) for k in critical if k > 1.0), default=math.inf)
    lower = max((float(k) for k in critical if k < 1.0), default=0.0)
    phase_margin, crossover, delay_margin = math.inf, math.nan, math.inf
    for margin, frequency in zip(phase_margins, gain_crossovers, strict=True):
        if margin < phase_margin:
            phase_margin, crossover = float(margin), float(frequency)
        lag = math.radians(margin) % (2 * math.pi)
        delay_margin = min(delay_margin, lag / frequency)
    return Margins(
        closed_loop_stable=stable,
        gain_margin=upper,
        gain_margin_lower=lower,
        phase_margin_deg=phase_margin,
        crossover_rad_s=crossover,
        delay_margin_s=float(delay_margin) if stable else 0.0,
        gain_crossovers_rad_s=[float(w) for w in gain_crossovers],
        phase_crossovers_rad_s=[float(w) for w in phase_crossovers],
    )


def default_frequencies(loop: BrokenLoop) -> np.ndarray:
    """A log grid from well below to well above the loop's dynamics (rad/s), for plots."""
    magnitudes = np.abs(np.linalg.eigvals(loop.closed_loop_matrix()))
    magnitudes = magnitudes[magnitudes > 1e-9]
    low = 1e-3 * (magnitudes.min() if magnitudes.size else 1.0)
    high = 1e3 * (magnitudes.max() if magnitudes.size else 1.0)
    return np.logspace(math.log10(low), math.log10(high), 6000)


def undamped_poles(loop: BrokenLoop) -> list:
    """The poles of L on the imaginary axis (Im > 0) that no zero of L cancels.

    At such a pole ``|L(jw)|`` is infinite and the phase jumps by 180 deg, so a
    Bode plot on a frequency grid shows a spike whose height is only the
    distance of the nearest grid point.

    Returns:
        ``[(pole, zeros of L)]`` for each such pole, by frequency.
    """
    system = loop.state_space()
    zeros = np.atleast_1d(system.zeros())
    found = []
    for pole in sorted(np.linalg.eigvals(loop.A), key=lambda p: p.imag):
        if pole.imag <= 0 or abs(pole.real) > _UNDAMPED * abs(pole):
            continue
        if zeros.size and np.min(np.abs(zeros - pole)) <= _CANCELLED * abs(pole):
            continue
        found.append((complex(pole), zeros))
    return found
