"""A model function written as text in a configuration file.

Plant engineers describe a new plant without writing Python: each model function is
an :class:`~dpfdi.expressions.Expression` over the group's input roles, linear in its
declared parameters, such as ``smooth(voltage*current) - r*smooth(current**2)``. The
regressors come from the expression's linear decomposition (the value at ``θ = 0`` and
the change from each unit parameter), so least squares identifies it like the built-in
thruster functions; the predicted variance is the base class's numerical propagation.
"""

from __future__ import annotations

import keyword
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ConfigError
from dpfdi.expressions import Expression
from dpfdi.filters import GaussianSmoother
from dpfdi.redundancy.model_function import ModelFunction

__all__ = ["ExpressionFunction"]

FloatArray = NDArray[np.float64]

#: Samples of the seeded test inputs on which linearity is checked at construction.
_PROBE_SAMPLES = 64
_PROBE_SEED = 20240611


class ExpressionFunction(ModelFunction):
    """A model function given by an expression over its inputs.

    The expression must be linear in its parameters.

    Parameters
    ----------
    expression
        The text, over the names in ``inputs`` and ``parameters``.
    inputs
        The input roles; a group maps each to one of its instruments.
    parameters
        The parameters to identify, in the order of the regressor columns.
    field
        The configuration entry the expression comes from, named in error messages.

    Raises
    ------
    ConfigError
        At construction, naming ``field``: a forbidden construct or unknown name, an
        input or a parameter declared twice, declared but unused, or an expression
        not linear in its parameters. The linearity check runs on seeded positive test
        inputs, so a bad configuration fails when it is loaded, not at sea.

    Examples
    --------
    >>> electrical = ExpressionFunction(
    ...     "smooth(voltage*current) - r*smooth(current**2)", ["current", "voltage"], ["r"]
    ... )
    >>> inputs = {"current": np.full(40, 100.0), "voltage": np.full(40, 10.0)}
    >>> constant, regressors = electrical.terms(inputs, GaussianSmoother())
    >>> round(float(constant[20]), 6), regressors.shape, round(float(regressors[20, 0]), 6)
    (1000.0, (40, 1), -10000.0)
    >>> ExpressionFunction("r**2 * current", ["current"], ["r"], field="functions.f.expression")
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    dpfdi.errors.ConfigError: functions.f.expression: 'r**2 * current' is not linear in ...
    """

    def __init__(
        self,
        expression: str,
        inputs: Sequence[str],
        parameters: Sequence[str] = (),
        *,
        field: str = "expression",
    ) -> None:
        self.roles = _names(inputs, "input", field)
        self.parameters = _names(parameters, "parameter", field)
        self.field = field
        if not self.roles:
            raise ConfigError(f"{field}: a model function needs at least one input")
        self.expression = Expression.parse(
            expression, variables=self.roles, parameters=self.parameters, field=field
        )
        for kind, declared, used in (
            ("input", self.roles, self.expression.variables_used),
            ("parameter", self.parameters, self.expression.parameters_used),
        ):
            unused = [name for name in declared if name not in used]
            if unused:
                raise ConfigError(
                    f"{field}: {expression!r} does not use the declared {kind} "
                    f"{', '.join(unused)}; remove it or use it in the expression"
                )
        generator = np.random.default_rng(_PROBE_SEED)
        probe = generator.uniform(0.5, 2.0, (len(self.roles), _PROBE_SAMPLES))
        self.expression.linear_decomposition(
            dict(zip(self.roles, probe, strict=True)), smoother=GaussianSmoother()
        )

    def __repr__(self) -> str:
        return (
            f"ExpressionFunction({self.expression.text!r}, inputs={list(self.roles)}, "
            f"parameters={list(self.parameters)})"
        )

    def terms(
        self, inputs: Mapping[str, FloatArray], smoother: GaussianSmoother
    ) -> tuple[FloatArray, FloatArray]:
        """The value at zero parameters, one regressor per parameter."""
        values = {role: np.asarray(inputs[role], dtype=float) for role in self.roles}
        constant, regressors = self.expression.linear_decomposition(values, smoother=smoother)
        if not self.parameters:
            return constant, np.zeros((*np.shape(constant), 0))
        return constant, np.stack([regressors[name] for name in self.parameters], axis=-1)


def _names(names: Sequence[str], kind: str, field: str) -> tuple[str, ...]:
    """The names as a tuple, refusing non-identifiers and repeats."""
    if isinstance(names, str):
        raise ConfigError(f"{field}: expected a list of {kind} names, got the text {names!r}")
    result = tuple(names)
    for name in result:
        if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name):
            raise ConfigError(
                f"{field}: {kind} name {name!r} is not a valid name "
                "(letters, digits and _, not starting with a digit)"
            )
    repeated = sorted({name for name in result if result.count(name) > 1})
    if repeated:
        raise ConfigError(f"{field}: {kind} {', '.join(repeated)} declared twice")
    return result
