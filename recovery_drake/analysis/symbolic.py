"""The quadrotor's linearisation at hover as formulas in its parameters.

``symbolic_hover_linearization`` converts the Quadrotor to the ``Expression``
scalar type, with its numeric parameters set to symbolic variables, and
differentiates the time derivatives it returns; ``formula_text`` prints an entry
as ``-1/m``, ``g``, ``1/Ixx``.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Expression, ExpressionKind, Jacobian, Variable

from recovery_drake.analysis.loops import QUADROTOR_INPUT_NAMES, QUADROTOR_STATE_NAMES
from recovery_drake.model.quadrotor_dynamics import QuadrotorConstants
from recovery_drake.model.state import POSITION, VECTOR3_SIZE, QuadrotorInput
from recovery_drake.scenario import Scenario
from recovery_drake.systems.quadrotor import Quadrotor

PARAMETER_NAMES = QuadrotorConstants.get_fields()
# How the symbolic linearisation names the Quadrotor's numeric parameters.
PARAMETER_SYMBOLS = {"mass": "m", "gravity": "g"}


@dataclass
class SymbolicLinearization:
    """A and B of the quadrotor at hover as Expressions in its parameters."""

    A: np.ndarray  # 12 x 12 of Expression
    B: np.ndarray  # 12 x 4 of Expression
    parameters: dict  # PARAMETER_NAMES entry -> Variable
    state_names: tuple = QUADROTOR_STATE_NAMES
    input_names: tuple = QUADROTOR_INPUT_NAMES

    def evaluate(self, parameter_values: dict) -> tuple:
        """(A, B) as floats for ``{parameter name: value}`` (PARAMETER_NAMES keys)."""
        environment = {
            self.parameters[name]: float(value) for name, value in parameter_values.items()
        }

        def numeric(matrix):
            return np.array([[entry.Evaluate(environment) for entry in row] for row in matrix])

        return numeric(self.A), numeric(self.B)

    def nonzero_entries(self) -> list:
        """``[(matrix, row name, column name, formula text)]`` for every nonzero entry."""
        entries = []
        for label, matrix, columns in (
            ("A", self.A, self.state_names),
            ("B", self.B, self.input_names),
        ):
            for i, row in enumerate(matrix):
                for j, entry in enumerate(row):
                    if not entry.EqualTo(Expression(0.0)):
                        entries.append(
                            (label, self.state_names[i], columns[j], formula_text(entry))
                        )
        return entries


def symbolic_hover_linearization(scenario: Scenario) -> SymbolicLinearization:
    """The quadrotor's A and B at hover (thrust m g, level, at rest), as formulas.

    The Quadrotor of the scenario's horizontal model is converted to the
    ``Expression`` scalar type; its numeric parameters (PARAMETER_NAMES) are
    set to symbolic variables (mass as ``m``, gravity as ``g``); its state and
    input to variables; the Jacobians of the time derivatives it evaluates are
    taken symbolically and the hover is substituted, ``F = m g``.  Rotor speed
    is zero, as in the plant (quadrotor_dynamics).
    """
    quadrotor = Quadrotor(
        parameters=scenario.quadrotor, horizontal_model=scenario.horizontal_model
    ).ToSymbolic()
    context = quadrotor.CreateDefaultContext()
    parameters = {name: Variable(PARAMETER_SYMBOLS.get(name, name)) for name in PARAMETER_NAMES}
    context.get_mutable_numeric_parameter(0).SetFromVector(
        np.array([Expression(parameters[name]) for name in PARAMETER_NAMES])
    )
    x = [Variable(name) for name in QUADROTOR_STATE_NAMES]
    u = [Variable(name) for name in QUADROTOR_INPUT_NAMES]
    context.SetContinuousState(np.array([Expression(v) for v in x]))
    quadrotor.get_thrust_and_torques_input_port().FixValue(
        context, np.array([Expression(v) for v in u])
    )
    quadrotor.get_external_force_input_port().FixValue(
        context, np.array([Expression(0.0)] * VECTOR3_SIZE)
    )
    xdot = quadrotor.EvalTimeDerivatives(context).CopyToVector()
    hover = {v: Expression(0.0) for v in x + u}
    for v, value in zip(x[POSITION], scenario.rally_point_m, strict=True):
        hover[v] = Expression(float(value))
    hover[QuadrotorInput(u).F] = parameters["mass"] * parameters["gravity"]

    def at_hover(matrix):
        return np.array([[simplify(entry.Substitute(hover)) for entry in row] for row in matrix])

    return SymbolicLinearization(
        A=at_hover(Jacobian(xdot, x)), B=at_hover(Jacobian(xdot, u)), parameters=parameters
    )


def simplify(expression: Expression) -> Expression:
    """Cancels common factors of a rational monomial expression.

    Drake keeps ``a / b`` as a division node, so ``(m g) / m`` stays as it is;
    rewritten as ``a * b^-1`` the product's factory merges the powers of equal
    bases and ``Expand`` collects the sum.
    """
    return _division_as_power(expression).Expand()


def _division_as_power(expression: Expression) -> Expression:
    kind = expression.get_kind()
    if kind in (ExpressionKind.Constant, ExpressionKind.Var):
        return expression
    function, arguments = expression.Unapply()
    arguments = [_division_as_power(a) if isinstance(a, Expression) else a for a in arguments]
    if kind == ExpressionKind.Div:
        numerator, denominator = arguments
        return numerator * denominator**-1
    return function(*arguments)


def formula_text(expression: Expression) -> str:
    """``-1/m``, ``g``, ``1/Ixx``: a product of powers written as a fraction."""
    kind = expression.get_kind()
    if kind == ExpressionKind.Constant:
        return f"{expression.Evaluate():g}"
    if kind == ExpressionKind.Var:
        return str(expression)
    coefficient, factors = 1.0, [expression]
    if kind == ExpressionKind.Mul:
        _, arguments = expression.Unapply()
        coefficient, factors = float(arguments[0]), arguments[1:]
    numerator, denominator = [], []
    for factor in factors:
        factor_kind = factor.get_kind()
        if factor_kind == ExpressionKind.Var:
            numerator.append(str(factor))
            continue
        if factor_kind != ExpressionKind.Pow:
            return str(expression)
        base, exponent = factor.Unapply()[1]
        if base.get_kind() != ExpressionKind.Var or exponent.get_kind() != ExpressionKind.Constant:
            return str(expression)
        power = exponent.Evaluate()
        text = str(base) if abs(power) == 1 else f"{base}^{abs(power):g}"
        (numerator if power > 0 else denominator).append(text)
    sign = "-" if coefficient < 0 else ""
    magnitude = abs(coefficient)
    top = " ".join(([f"{magnitude:g}"] if magnitude != 1 or not numerator else []) + numerator)
    if not denominator:
        return sign + top
    bottom = denominator[0] if len(denominator) == 1 else "(" + " ".join(denominator) + ")"
    return f"{sign}{top}/{bottom}"
