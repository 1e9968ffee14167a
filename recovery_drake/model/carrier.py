"""The carrier's manoeuvres: its prescribed translational acceleration a_C(t).

Not in the paper, whose carrier flies at constant velocity (assumption 1), so
that its frame N is inertial.  A carrier that accelerates at a_C makes N a
translating, accelerating frame: in it every body of mass m feels, besides its
real forces, the fictitious force ``-m a_C`` (d'Alembert; e.g. Goldstein,
Poole and Safko, "Classical Mechanics", 3rd ed., section 4.10): gravity
becomes ``g - a_C``.  N does not rotate (the carrier's attitude is held), so
there are no Euler, centrifugal or Coriolis terms.

Each manoeuvre is a smooth bump of acceleration over [start, start + T]::

    a_C(t) = a_peak (1 - cos(2 pi s / T)) / 2,   s = t - start in [0, T]

zero at both ends (no jerk step), which changes the carrier's velocity by
``a_peak T / 2``; a climb of 1 m/s in 2 s is ``a_peak = (0, 0, -1)`` m/s^2
along N (down is +z).  Its integrals, the velocity change and the
displacement, are written out below for the air's velocity and for an
inertial-frame check.  Vectors are along N's axes.
"""

from collections.abc import Sequence

import numpy as np
import pydrake.math as drake_math
from pydrake.common.containers import namedview

from recovery_drake.model.scalar import select

# One row of a manoeuvre table: its start (s), duration T (s) and peak
# acceleration along N (m/s^2).
ManoeuvreRow = namedview("ManoeuvreRow", ("start", "duration", "a_x", "a_y", "a_z"))
MANOEUVRE_ROW_SIZE = len(ManoeuvreRow.get_fields())


def _bumps(t, manoeuvres: Sequence, during, after):
    """Sum over the table of ``a_peak * during(s, T)`` while s in [0, T], ``a_peak *
    after(s, T)`` once s > T, zero before; any scalar type."""
    total = [0.0 * t, 0.0 * t, 0.0 * t]
    for row in manoeuvres:
        m = ManoeuvreRow(np.asarray(row, dtype=float))
        s = t - m.start
        shape = select(
            s < 0.0, 0.0 * s, select(s > m.duration, after(s, m.duration), during(s, m.duration))
        )
        total = [total[0] + m.a_x * shape, total[1] + m.a_y * shape, total[2] + m.a_z * shape]
    return np.array(total)


def carrier_acceleration(t, manoeuvres: Sequence) -> np.ndarray:
    """a_C(t) along N (m/s^2), any scalar type."""
    return _bumps(
        t,
        manoeuvres,
        lambda s, T: 0.5 * (1.0 - drake_math.cos(2.0 * np.pi * s / T)),
        lambda s, T: 0.0 * s,
    )


def carrier_velocity_change(t, manoeuvres: Sequence) -> np.ndarray:
    """The integral of a_C from 0 to t: ``a_peak / 2 (s - T sin(2 pi s / T) / (2 pi))``."""
    return _bumps(
        t,
        manoeuvres,
        lambda s, T: 0.5 * (s - T / (2.0 * np.pi) * drake_math.sin(2.0 * np.pi * s / T)),
        lambda s, T: 0.5 * T + 0.0 * s,
    )


def carrier_displacement(t, manoeuvres: Sequence) -> np.ndarray:
    """The double integral of a_C: ``a_peak / 2 (s^2 / 2 + (T / 2 pi)^2 (cos(2 pi s / T) - 1))``,
    then ``a_peak T^2 / 4 + a_peak T / 2 (s - T)`` (m, relative to constant velocity)."""
    return _bumps(
        t,
        manoeuvres,
        lambda s, T: (
            0.5
            * (0.5 * s**2 + (T / (2.0 * np.pi)) ** 2 * (drake_math.cos(2.0 * np.pi * s / T) - 1.0))
        ),
        lambda s, T: 0.25 * T**2 + 0.5 * T * (s - T),
    )


def carrier_inertial_force(t, manoeuvres: Sequence, mass_kg: float) -> np.ndarray:
    """The fictitious force ``-m a_C(t)`` on a body of mass m, along N (N)."""
    return -mass_kg * carrier_acceleration(t, manoeuvres)
