"""Safe arithmetic expressions over instruments and parameters.

Plant engineers write the model functions of a configuration file as text, such as
``a*smooth(v*i) - r*smooth(i**2)``. The text is parsed by :func:`ast.parse` and only a
whitelist of syntax becomes evaluator closures: numbers, the declared names, arithmetic
and a fixed set of vectorised functions. The text is never compiled or handed to
``eval``, so no Python builtin, attribute or module is reachable from it.
"""

from __future__ import annotations

import ast
import difflib
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from dpfdi.errors import ConfigError

if TYPE_CHECKING:
    from dpfdi.identify.derivatives import GaussianSmoother

__all__ = ["MAXIMUM_DEPTH", "MAXIMUM_EXPONENT", "MAXIMUM_LENGTH", "Expression"]

FloatArray = NDArray[np.float64]

MAXIMUM_LENGTH = 2000
"""Longest accepted expression text, in characters."""
MAXIMUM_DEPTH = 50
"""Deepest accepted nesting of operations and function calls."""
MAXIMUM_EXPONENT = 8
"""Largest magnitude of an exponent written as a number after ``**``."""

_LINEARITY_SEED = 20240611


@dataclass(frozen=True)
class _Context:
    values: Mapping[str, FloatArray]
    smoother: GaussianSmoother | None
    shape: tuple[int, ...]


_Evaluator = Callable[[_Context], FloatArray]


def _filter(context: _Context, signal: FloatArray, *, derivative: bool) -> FloatArray:
    smoother = context.smoother
    if smoother is None:
        raise ValueError("smooth and derivative need a smoother")
    full = np.broadcast_to(signal, context.shape)
    return smoother.derivative(full) if derivative else smoother.smooth(full)


_FUNCTIONS: dict[str, tuple[int, Callable[..., FloatArray]]] = {
    "abs": (1, lambda context, x: np.abs(x)),
    "derivative": (1, lambda context, x: _filter(context, x, derivative=True)),
    "exp": (1, lambda context, x: np.exp(x)),
    "log": (1, lambda context, x: np.log(x)),
    "maximum": (2, lambda context, a, b: np.maximum(a, b)),
    "minimum": (2, lambda context, a, b: np.minimum(a, b)),
    "negative": (1, lambda context, x: np.minimum(x, 0.0)),
    "positive": (1, lambda context, x: np.maximum(x, 0.0)),
    "sign": (1, lambda context, x: np.sign(x)),
    "smooth": (1, lambda context, x: _filter(context, x, derivative=False)),
    "sqrt": (1, lambda context, x: np.sqrt(x)),
    "where_positive": (3, lambda context, c, a, b: np.where(c >= 0.0, a, b)),
}
_FUNCTION_LIST = ", ".join(sorted(_FUNCTIONS))
_ALLOWED = (
    "expressions may use numbers, the instruments and parameters, + - * / **, parentheses "
    f"and the functions {_FUNCTION_LIST}"
)

_BINARY: dict[type[ast.operator], Callable[[FloatArray, FloatArray], FloatArray]] = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.divide,
    ast.Pow: np.power,
}
_CHAINS = ({ast.Add, ast.Sub}, {ast.Mult, ast.Div})
_OPERATOR_SYMBOLS = {
    ast.Mod: "%",
    ast.FloorDiv: "//",
    ast.MatMult: "@",
    ast.LShift: "<<",
    ast.RShift: ">>",
    ast.BitOr: "|",
    ast.BitAnd: "&",
    ast.BitXor: "^ (write ** for a power)",
    ast.Invert: "~",
    ast.Not: "not",
}
_CONSTRUCTS: dict[type[ast.AST], str] = {
    ast.Attribute: "attribute access",
    ast.Subscript: "a subscript",
    ast.Lambda: "a lambda",
    ast.ListComp: "a comprehension",
    ast.SetComp: "a comprehension",
    ast.DictComp: "a comprehension",
    ast.GeneratorExp: "a comprehension",
    ast.Compare: "a comparison",
    ast.BoolOp: "a boolean operator (and, or)",
    ast.IfExp: "a conditional expression (if ... else)",
    ast.NamedExpr: "an assignment (:=)",
    ast.Tuple: "a tuple",
    ast.List: "a list",
    ast.Set: "a set",
    ast.Dict: "a dictionary",
    ast.JoinedStr: "an f-string",
    ast.Starred: "a starred argument",
    ast.Await: "await",
    ast.Yield: "yield",
    ast.YieldFrom: "yield",
}
_CONSTANT_KINDS: dict[type, str] = {
    str: "a string",
    bytes: "bytes",
    bool: "True or False",
    complex: "a complex number",
    type(None): "None",
    type(Ellipsis): "an ellipsis (...)",
}


def _quote(text: str) -> str:
    return repr(text if len(text) <= 80 else text[:77] + "...")


def _names(kind: str, names: Collection[str]) -> str:
    return f"the {kind} are {', '.join(sorted(names))}" if names else f"there are no {kind}"


class _Compiler:
    """Turns a whitelisted syntax tree into evaluator closures, refusing anything else."""

    def __init__(
        self, text: str, field: str, variables: frozenset[str], parameters: frozenset[str]
    ) -> None:
        self.text = text
        self.field = field
        self.variables = variables
        self.parameters = parameters
        self.variables_used: set[str] = set()
        self.parameters_used: set[str] = set()
        self.needs_smoother = False

    def error(self, problem: str, hint: str = _ALLOWED) -> ConfigError:
        return ConfigError(f"{self.field}: {_quote(self.text)} {problem}; {hint}")

    def refuse(self, construct: str) -> ConfigError:
        return self.error(f"uses {construct}, which is not allowed")

    def convert(self, node: ast.expr, depth: int) -> _Evaluator:
        if depth > MAXIMUM_DEPTH:
            raise self.error(
                f"nests operations more than {MAXIMUM_DEPTH} levels deep",
                "split it into simpler expressions",
            )
        if isinstance(node, ast.Constant):
            return self.constant(node.value)
        if isinstance(node, ast.Name):
            return self.name(node.id)
        if isinstance(node, ast.UnaryOp):
            return self.unary(node, depth)
        if isinstance(node, ast.BinOp):
            return self.binary(node, depth)
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        raise self.refuse(_CONSTRUCTS.get(type(node), f"the construct {type(node).__name__}"))

    def constant(self, value: object) -> _Evaluator:
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise self.refuse(_CONSTANT_KINDS.get(type(value), f"the constant {value!r}"))
        try:
            number = np.asarray(float(value))
        except OverflowError:
            number = np.asarray(np.inf)
        if not np.isfinite(number):
            raise self.error("uses a number too large for floating point", _ALLOWED)
        return lambda context: number

    def name(self, name: str) -> _Evaluator:
        if name in self.variables:
            self.variables_used.add(name)
        elif name in self.parameters:
            self.parameters_used.add(name)
        else:
            close = difflib.get_close_matches(name, self.variables | self.parameters, n=1)
            guess = f"did you mean {close[0]!r}? " if close else ""
            known = f"{_names('instruments', self.variables)} and "
            raise self.error(
                f"uses the unknown name {name!r}",
                guess + known + _names("parameters", self.parameters),
            )
        return lambda context: context.values[name]

    def unary(self, node: ast.UnaryOp, depth: int) -> _Evaluator:
        if not isinstance(node.op, ast.USub | ast.UAdd):
            raise self.refuse(f"the operator {_OPERATOR_SYMBOLS[type(node.op)]}")
        operand = self.convert(node.operand, depth + 1)
        if isinstance(node.op, ast.UAdd):
            return operand
        return lambda context: np.negative(operand(context))

    def binary(self, node: ast.BinOp, depth: int) -> _Evaluator:
        operator = type(node.op)
        if operator not in _BINARY:
            raise self.refuse(f"the operator {_OPERATOR_SYMBOLS[operator]}")
        if operator is ast.Pow:
            return self.power(node, depth)
        # A left-deep chain such as a + b - c + ... is one n-ary node, so that long sums
        # neither count as nesting nor recurse once per term.
        group = next(chain for chain in _CHAINS if operator in chain)
        steps: list[tuple[ast.operator, ast.expr]] = []
        current: ast.expr = node
        while isinstance(current, ast.BinOp) and type(current.op) in group:
            steps.append((current.op, current.right))
            current = current.left
        first = self.convert(current, depth + 1)
        rest = [
            (_BINARY[type(op)], self.convert(right, depth + 1)) for op, right in reversed(steps)
        ]

        def evaluate(context: _Context) -> FloatArray:
            result = first(context)
            for operation, operand in rest:
                result = operation(result, operand(context))
            return result

        return evaluate

    def power(self, node: ast.BinOp, depth: int) -> _Evaluator:
        exponent_node = node.right
        while isinstance(exponent_node, ast.UnaryOp) and isinstance(
            exponent_node.op, ast.USub | ast.UAdd
        ):
            exponent_node = exponent_node.operand
        if isinstance(exponent_node, ast.Constant):
            value = exponent_node.value
            if isinstance(value, int | float) and abs(value) > MAXIMUM_EXPONENT:
                shown = value if len(str(value)) <= 20 else "a huge number"
                raise self.error(
                    f"raises to the power {shown}, which is not allowed",
                    f"a number after ** may be at most {MAXIMUM_EXPONENT} in magnitude",
                )
        base = self.convert(node.left, depth + 1)
        exponent = self.convert(node.right, depth + 1)
        return lambda context: np.power(base(context), exponent(context))

    def call(self, node: ast.Call, depth: int) -> _Evaluator:
        if not isinstance(node.func, ast.Name):
            raise self.refuse("a call of something other than a function name")
        name = node.func.id
        if name not in _FUNCTIONS:
            raise self.error(
                f"calls the unknown function {name!r}", f"the functions are {_FUNCTION_LIST}"
            )
        if node.keywords:
            raise self.error(
                f"passes a keyword argument to {name}, which is not allowed",
                "functions take positional arguments only",
            )
        arity, function = _FUNCTIONS[name]
        if len(node.args) != arity:
            plural = "s" if arity > 1 else ""
            raise self.error(
                f"calls {name} with {len(node.args)} arguments",
                f"{name} takes {arity} argument{plural}",
            )
        arguments = [self.convert(argument, depth + 1) for argument in node.args]
        self.needs_smoother = self.needs_smoother or name in ("smooth", "derivative")
        return lambda context: function(context, *(argument(context) for argument in arguments))


class Expression:
    """A parsed, safe arithmetic expression; build one with :meth:`parse`.

    Examples
    --------
    >>> expression = Expression.parse("a*x + b", variables=["x"], parameters=["a", "b"])
    >>> expression.evaluate({"x": np.array([1.0, 2.0]), "a": 2.0, "b": 0.5})
    array([2.5, 4.5])
    >>> constant, regressors = expression.linear_decomposition({"x": np.array([1.0, 2.0])})
    >>> constant, regressors["a"], regressors["b"]
    (array([0., 0.]), array([1., 2.]), array([1., 1.]))
    >>> Expression.parse("x.__class__", variables=["x"], field="groups[0].expression")
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    dpfdi.errors.ConfigError: groups[0].expression: 'x.__class__' uses attribute access, ...
    """

    __slots__ = (
        "_field",
        "_needs_smoother",
        "_parameters",
        "_parameters_used",
        "_root",
        "_text",
        "_variables_used",
    )

    def __init__(
        self,
        text: str,
        field: str,
        compiler: _Compiler,
        root: _Evaluator,
        parameters: tuple[str, ...],
    ) -> None:
        self._text = text
        self._field = field
        self._root = root
        self._parameters = parameters
        self._variables_used = frozenset(compiler.variables_used)
        self._parameters_used = frozenset(compiler.parameters_used)
        self._needs_smoother = compiler.needs_smoother

    @classmethod
    def parse(
        cls,
        text: str,
        *,
        variables: Collection[str],
        parameters: Collection[str] = (),
        field: str = "expression",
    ) -> Expression:
        """Parse ``text``, refusing with :class:`ConfigError` anything not whitelisted.

        ``variables`` are the instruments (signals) and ``parameters`` the constants to be
        identified; ``field`` names the configuration entry in error messages.
        """
        if not isinstance(text, str):
            raise ConfigError(f"{field}: expected the expression as text, got {text!r}")
        overlap = set(variables) & set(parameters)
        if overlap:
            names = ", ".join(sorted(overlap))
            raise ConfigError(f"{field}: {names} declared both as instrument and parameter")
        declared = tuple(dict.fromkeys(parameters))
        compiler = _Compiler(text, field, frozenset(variables), frozenset(declared))
        if not text.strip():
            raise compiler.error("is empty", _ALLOWED)
        if len(text) > MAXIMUM_LENGTH:
            raise compiler.error(
                f"is {len(text)} characters long", f"the limit is {MAXIMUM_LENGTH} characters"
            )
        source = text.strip()
        try:
            tree = ast.parse(source, mode="eval")
        except SyntaxError as error:
            column = (error.offset or 1) + (len(text) - len(text.lstrip()))
            where = f"line {error.lineno}, column" if (error.lineno or 1) > 1 else "column"
            problem = f"is not a valid expression ({error.msg} at {where} {column})"
            raise compiler.error(problem, _ALLOWED) from None
        except (RecursionError, MemoryError):
            raise compiler.error(
                f"nests operations more than {MAXIMUM_DEPTH} levels deep",
                "split it into simpler expressions",
            ) from None
        except ValueError as error:
            raise compiler.error(f"is not a valid expression ({error})", _ALLOWED) from None
        root = compiler.convert(tree.body, 1)
        return cls(text, field, compiler, root, declared)

    @property
    def text(self) -> str:
        """The expression as written."""
        return self._text

    @property
    def variables_used(self) -> frozenset[str]:
        """Instruments that appear in the expression."""
        return self._variables_used

    @property
    def parameters_used(self) -> frozenset[str]:
        """Parameters that appear in the expression."""
        return self._parameters_used

    @property
    def needs_smoother(self) -> bool:
        """Whether the expression calls ``smooth`` or ``derivative``."""
        return self._needs_smoother

    def __repr__(self) -> str:
        return f"Expression({self._text!r})"

    def evaluate(
        self,
        values: Mapping[str, FloatArray | float],
        *,
        smoother: GaussianSmoother | None = None,
    ) -> FloatArray:
        """Value of the expression, sample by sample.

        Arrays in ``values`` must share one length and numbers are broadcast over it.
        ``smooth`` and ``derivative`` filter through ``smoother``, whose ``margin`` end
        samples are edge-affected. Invalid operations give nan or inf silently, as numpy
        does, because data with a dead sensor must not flood the log with warnings.
        """
        if self._needs_smoother and smoother is None:
            raise ValueError(
                f"{self._field}: {_quote(self._text)} uses smooth or derivative, "
                "which need a smoother: pass smoother=GaussianSmoother(...)"
            )
        names = sorted(self._variables_used | self._parameters_used)
        missing = [name for name in names if name not in values]
        if missing:
            raise ConfigError(
                f"{self._field}: {_quote(self._text)} needs values for {', '.join(missing)}"
            )
        arrays = {name: np.asarray(values[name], dtype=float) for name in names}
        shapes = {name: array.shape for name, array in arrays.items() if array.ndim}
        if any(len(shape) > 1 for shape in shapes.values()) or len(set(shapes.values())) > 1:
            found = ", ".join(f"{name} has shape {shape}" for name, shape in shapes.items())
            raise ValueError(
                f"{self._field}: values must be numbers or equal-length 1-D arrays; {found}"
            )
        shape = next(iter(shapes.values()), ())
        with np.errstate(all="ignore"):
            result = self._root(_Context(arrays, smoother, shape))
        return np.array(np.broadcast_to(result, shape), dtype=float)

    def linear_decomposition(
        self,
        values: Mapping[str, FloatArray | float],
        *,
        smoother: GaussianSmoother | None = None,
        tolerance: float = 1e-6,
    ) -> tuple[FloatArray, dict[str, FloatArray]]:
        """Parameter-free part and one regressor per parameter.

        Returns ``f0 = f(θ=0)`` and, for each declared parameter ``p`` in declaration
        order, ``f(θ=e_p) - f0``, so that ``f(θ) = f0 + Σ θ_p·regressor_p``. The identity is
        then checked at one all-negative and one all-positive seeded parameter vector, with
        magnitudes away from 0 and 1 so that ``abs``, ``positive`` and powers show, to
        relative ``tolerance``; parameter values in ``values`` are ignored.

        Raises
        ------
        ConfigError
            If the expression is not linear in its parameters, since model functions are
            identified by least squares.
        """
        if not tolerance > 0:
            raise ValueError(f"tolerance must be positive, got {tolerance}")
        parameters = self._parameters
        zero = dict.fromkeys(parameters, 0.0)

        def at(theta: Mapping[str, float]) -> FloatArray:
            return self.evaluate({**values, **theta}, smoother=smoother)

        constant = at(zero)
        with np.errstate(all="ignore"):
            regressors = {name: at({**zero, name: 1.0}) - constant for name in parameters}
            generator = np.random.default_rng(_LINEARITY_SEED)
            for sign in (-1.0, 1.0) if parameters else ():
                magnitudes = generator.uniform(0.5, 2.0, len(parameters))
                theta = {name: sign * float(m) for name, m in zip(parameters, magnitudes)}
                actual = at(theta)
                terms = [theta[name] * regressors[name] for name in parameters]
                predicted = constant + sum(terms)
                scale = np.abs(actual) + np.abs(constant) + sum(np.abs(term) for term in terms)
                agree = (
                    (actual == predicted)
                    | (np.abs(actual - predicted) <= tolerance * scale)
                    | (np.isnan(actual) & np.isnan(predicted))
                )
                if not np.all(agree):
                    raise ConfigError(
                        f"{self._field}: {_quote(self._text)} is not linear in its parameters "
                        f"{', '.join(parameters)}; model functions must be linear in their "
                        "parameters so that least squares can identify them"
                    )
        return constant, regressors
