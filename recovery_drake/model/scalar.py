"""Scalar-generic helpers for systems that run on float, AutoDiffXd and Expression.

Python's ``min``, ``max`` and ``if`` cannot act on a symbolic Expression (its
comparisons are Formulas), and Python's ``min`` on AutoDiffXd would return a
float that drops derivatives.  Drake's ``pydrake.math.min/max`` and
``pydrake.symbolic.if_then_else`` keep every scalar type, so the templated
systems use these.
"""

import pydrake.math as drake_math
from pydrake.symbolic import Expression, Formula, if_then_else


def clip(value, lower: float, upper: float):
    """Clamps ``value`` to [lower, upper] for float, AutoDiffXd or Expression."""
    if isinstance(value, float):  # the simulation's hot path: no pybind calls.
        return lower if value < lower else upper if value > upper else value
    return drake_math.min(drake_math.max(value, lower), upper)


def select(condition, if_true, if_false):
    """Returns ``if_true`` where ``condition`` holds, else ``if_false``.

    ``condition`` is a bool (float/AutoDiffXd) or a symbolic Formula.
    """
    if isinstance(condition, Formula):
        return if_then_else(condition, _as_expression(if_true), _as_expression(if_false))
    return if_true if condition else if_false


def _as_expression(value) -> Expression:
    return value if isinstance(value, Expression) else Expression(value)
