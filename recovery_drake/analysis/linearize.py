"""Drake's Linearize, with its failures as one-line errors, and the linear model it gives.

Everything in ``analysis`` linearises the package's own systems with
``pydrake.systems.primitives.Linearize``, which differentiates through the
AutoDiffXd scalar type (no finite differences).  ``AnalysisError`` is the one
error the analysis raises for a point or a system it cannot analyse; the CLI
prints it in one line.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import (
    Context,
    InputPortSelection,
    OutputPortSelection,
    System,
)
from pydrake.systems.primitives import Linearize


class AnalysisError(ValueError):
    """An operating point that is not an equilibrium, or a system that cannot be linearised."""


@dataclass
class LinearModel:
    """``xdot = A x + B u`` about an operating point (deviations from it).

    ``B`` is ``None`` for an autonomous (closed-loop) model.
    """

    A: np.ndarray
    B: np.ndarray | None
    state_names: tuple
    input_names: tuple = ()

    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues of A."""
        return np.linalg.eigvals(self.A)


def linearize(
    system: System,
    context: Context,
    *,
    input_port_index=InputPortSelection.kNoInput,
    output_port_index=OutputPortSelection.kNoOutput,
    what: str,
    equilibrium_check_tolerance: float = 1e-6,
):
    """Drake's Linearize (AutoDiffXd), with its failures as one-line AnalysisErrors.

    Linearize copies the context's parameters into its AutoDiffXd context, so
    gains set in a Context (CascadeController.SetGains) are the ones linearised.

    Args:
        system: as for ``pydrake.systems.primitives.Linearize``.
        context: the operating point (state, fixed inputs, parameters).
        input_port_index: the input port to keep (default none).
        output_port_index: the output port to keep (default none).
        what: names the system in the error message.
        equilibrium_check_tolerance: Linearize's own check that xdot = 0.

    Returns:
        The LinearSystem.

    Raises:
        AnalysisError: the system does not convert to AutoDiffXd, the point
            is not an equilibrium, or the Jacobians are not finite.
    """
    try:
        linear = Linearize(
            system,
            context,
            input_port_index=input_port_index,
            output_port_index=output_port_index,
            equilibrium_check_tolerance=equilibrium_check_tolerance,
        )
    except (RuntimeError, ValueError, TypeError) as error:
        first_line = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise AnalysisError(f"cannot linearise {what}: {first_line}") from None
    for name in ("A", "B", "C", "D"):
        matrix = getattr(linear, name)()
        if not np.all(np.isfinite(matrix)):
            raise AnalysisError(f"cannot linearise {what}: its Jacobian {name} is not finite")
    return linear
