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
    from dpfdi.filters import GaussianSmoother

__all__ = ["MAXIMUM_DEPTH", "MAXIMUM_EXPONENT", "MAXIMUM_LENGTH", "Expression"]

FloatArray = NDArray[np.float64]

MAXIMUM_LENGTH = 2000  # characters of expression text
MAXIMUM_DEPTH = 50  # nested operations and function calls
MAXIMUM_EXPONENT = 8  # magnitude of a number written after **

_LINEARITY_SEED = 20240611


@dataclass(frozen=True)
class _Context:
    values: Mapping[str, FloatArray]
    smoother: GaussianSmoother | None
    shape: tuple[int, ...]


_Evaluator = Callable[[_Context], FloatArray]


def _filter(context: _Context, signal: FloatArray, *, derivative: bool) -> FloatArray:
    smoother = context.smoother
    assert smoother is not None, "Expression.evaluate checks that a smoother is given"
    full = np.broadcast_to(signal, context.shape)
    return smoother.derivative(full) if derivative else smoother.smooth(full)


def _where_positive(condition: FloatArray, value: FloatArray, otherwise: FloatArray) -> FloatArray:
    return np.where(condition >= 0.0, value, otherwise)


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
    "where_positive": (3, lambda context, c, a, b: _where_positive(c, a, b)),
}
_FUNCTION_LIST = ", ".join(sorted(_FUNCTIONS))
_ALLOWED = (
    "expressions may use numbers, the instruments and parameters, + - * / **, parentheses "
    f"and the functions {_FUNCTION_LIST}"
)

_BINARY: dict[type[ast.AST], Callable[[FloatArray, FloatArray], FloatArray]] = {
    ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply, ast.Div: np.divide,
}  # fmt: skip
_CHAINS = ({ast.Add, ast.Sub}, {ast.Mult, ast.Div})
_OPERATORS = (ast.Mod, ast.FloorDiv, ast.MatMult, ast.LShift, ast.RShift, ast.BitOr, ast.BitAnd)
_SYMBOLS = ("%", "//", "@", "<<", ">>", "|", "&")
_REFUSED: dict[type[ast.AST], str] = {
    ast.Attribute: "attribute access",
    ast.Subscript: "a subscript",
    ast.Lambda: "a lambda",
    ast.Compare: "a comparison",
    ast.BoolOp: "a boolean operator (and, or)",
    ast.IfExp: "a conditional expression (if ... else)",
    ast.NamedExpr: "an assignment (:=)",
    ast.JoinedStr: "an f-string",
    ast.Starred: "a starred argument",
    **dict.fromkeys((ast.Tuple, ast.List, ast.Set, ast.Dict), "a tuple, list, set or dictionary"),
    ast.BitXor: "the operator ^ (** is the power)",
    ast.Invert: "the operator ~",
    ast.Not: "the operator not",
    **dict.fromkeys((ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp), "a comprehension"),
    **{op: f"the operator {symbol}" for op, symbol in zip(_OPERATORS, _SYMBOLS, strict=True)},
}
_CONSTANT_KINDS = {str: "a string", bytes: "bytes", bool: "True or False"}


def _quote(text: str) -> str:
    return repr(text if len(text) <= 80 else text[:77] + "...")


class _Compiler:
    """Turns a whitelisted syntax tree into evaluator closures, refusing anything else."""

    def __init__(
        self, text: str, field: str, variables: Collection[str], parameters: tuple[str, ...]
    ) -> None:
        self.text, self.field = text, field
        self.variables, self.parameters = frozenset(variables), frozenset(parameters)
        self.variables_used: set[str] = set()
        self.parameters_used: set[str] = set()
        self.needs_smoother = False

    def error(self, problem: str, hint: str = _ALLOWED) -> ConfigError:
        return ConfigError(f"{self.field}: {_quote(self.text)} {problem}; {hint}")

    def refuse(self, construct: str) -> ConfigError:
        return self.error(f"uses {construct}, which is not allowed")

    def too_deep(self) -> ConfigError:
        return self.error(
            f"nests operations more than {MAXIMUM_DEPTH} levels deep",
            "split it into simpler model functions",
        )

    def convert(self, node: ast.expr, depth: int) -> _Evaluator:
        if depth > MAXIMUM_DEPTH:
            raise self.too_deep()
        if isinstance(node, ast.Constant):
            return self.constant(node.value)
        if isinstance(node, ast.Name):
            return self.name(node.id)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            operand = self.convert(node.operand, depth + 1)
            if isinstance(node.op, ast.UAdd):
                return operand
            return lambda context: np.negative(operand(context))
        if isinstance(node, ast.UnaryOp | ast.BinOp) and type(node.op) in _REFUSED:
            raise self.refuse(_REFUSED[type(node.op)])
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow):
            return self.power(node, depth)
        if isinstance(node, ast.BinOp):
            return self.chain(node, depth)
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        raise self.refuse(_REFUSED.get(type(node), f"the construct {type(node).__name__}"))

    def constant(self, value: object) -> _Evaluator:
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise self.refuse(_CONSTANT_KINDS.get(type(value), f"the constant {value!r}"))
        number = np.asarray(float(value) if abs(value) < 1e308 else np.inf)
        if not np.isfinite(number):
            raise self.error("uses a number too large for floating point")
        return lambda context: number

    def name(self, name: str) -> _Evaluator:
        if name in self.variables:
            self.variables_used.add(name)
        elif name in self.parameters:
            self.parameters_used.add(name)
        else:
            close = difflib.get_close_matches(name, self.variables | self.parameters, n=1)
            declared = {"instruments": self.variables, "parameters": self.parameters}
            known = [
                f"the {kind} are {', '.join(sorted(names))}" if names else f"there are no {kind}"
                for kind, names in declared.items()
            ]
            guess = f"did you mean {close[0]!r}? " if close else ""
            raise self.error(f"uses the unknown name {name!r}", guess + " and ".join(known))
        return lambda context: context.values[name]

    def chain(self, node: ast.BinOp, depth: int) -> _Evaluator:
        # A left-deep chain such as a + b - c + ... is one n-ary node, so that a long sum
        # neither counts as nesting nor recurses once per term.
        group = next(chain for chain in _CHAINS if type(node.op) in chain)
        steps: list[tuple[ast.operator, ast.expr]] = []
        current: ast.expr = node
        while isinstance(current, ast.BinOp) and type(current.op) in group:
            steps.append((current.op, current.right))
            current = current.left
        first = self.convert(current, depth + 1)
        rest = [(_BINARY[type(op)], self.convert(right, depth + 1)) for op, right in steps[::-1]]

        def evaluate(context: _Context) -> FloatArray:
            result = first(context)
            for operation, operand in rest:
                result = operation(result, operand(context))
            return result

        return evaluate

    def power(self, node: ast.BinOp, depth: int) -> _Evaluator:
        written = node.right
        while isinstance(written, ast.UnaryOp) and isinstance(written.op, ast.USub | ast.UAdd):
            written = written.operand
        value = written.value if isinstance(written, ast.Constant) else 0
        if isinstance(value, int | float) and abs(value) > MAXIMUM_EXPONENT:
            raise self.error(
                f"raises to the power {value if len(str(value)) <= 20 else 'of a huge number'}",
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
            raise self.error(
                f"calls {name} with {len(node.args)} arguments",
                f"{name} takes {arity} argument{'s' if arity > 1 else ''}",
            )
        arguments = [self.convert(argument, depth + 1) for argument in node.args]
        self.needs_smoother = self.needs_smoother or name in ("smooth", "derivative")
        return lambda context: function(context, *(argument(context) for argument in arguments))


@dataclass(frozen=True, eq=False, repr=False)
class Expression:
    """A parsed, safe arithmetic expression; build one with :meth:`parse`.

    Attributes
    ----------
    text
        The expression as written.
    variables_used, parameters_used
        The instruments and the parameters that appear in it.
    needs_smoother
        Whether it calls ``smooth`` or ``derivative``.
    field
        The configuration entry it came from, named in error messages.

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

    text: str
    variables_used: frozenset[str]
    parameters_used: frozenset[str]
    needs_smoother: bool
    field: str
    _parameters: tuple[str, ...]
    _root: _Evaluator

    def __repr__(self) -> str:
        return f"Expression({self.text!r})"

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
        overlap = ", ".join(sorted(set(variables) & set(parameters)))
        if overlap:
            raise ConfigError(f"{field}: {overlap} declared both as instrument and parameter")
        declared = tuple(dict.fromkeys(parameters))
        compiler = _Compiler(text, field, variables, declared)
        if not text.strip():
            raise compiler.error("is empty")
        if len(text) > MAXIMUM_LENGTH:
            raise compiler.error(
                f"is {len(text)} characters long", f"the limit is {MAXIMUM_LENGTH} characters"
            )
        # Line breaks count as spaces, so that a long model function may span lines.
        source = text.replace("\r", " ").replace("\n", " ").lstrip()
        try:
            tree = ast.parse(source.rstrip(), mode="eval")
        except SyntaxError as error:
            position = len(text) - len(source) + (error.offset or len(source) + 1) - 1
            column = position - text.rfind("\n", 0, position)
            line_number = text.count("\n", 0, position) + 1
            line = f"line {line_number}, " if "\n" in text else ""
            raise compiler.error(
                f"is not a valid expression ({error.msg} at {line}column {column})"
            ) from None
        except (RecursionError, MemoryError):
            raise compiler.too_deep() from None
        except ValueError as error:
            raise compiler.error(f"is not a valid expression ({error})") from None
        root = compiler.convert(tree.body, 1)
        used = frozenset(compiler.variables_used), frozenset(compiler.parameters_used)
        return cls(text, *used, compiler.needs_smoother, field, declared, root)

    def evaluate(
        self, values: Mapping[str, FloatArray | float], *, smoother: GaussianSmoother | None = None
    ) -> FloatArray:
        """Value of the expression, sample by sample.

        Arrays in ``values`` must share one length and numbers are broadcast over it.
        ``smooth`` and ``derivative`` filter through ``smoother``, whose ``margin`` end
        samples are edge-affected. Invalid operations give nan or inf silently, as numpy
        does, so that data from a dead sensor does not flood the log with warnings.
        """
        quoted = f"{self.field}: {_quote(self.text)}"
        if self.needs_smoother and smoother is None:
            raise ValueError(f"{quoted} uses smooth or derivative, which need a smoother")
        names = sorted(self.variables_used | self.parameters_used)
        missing = [name for name in names if name not in values]
        if missing:
            raise ConfigError(f"{quoted} needs values for {', '.join(missing)}")
        arrays = {name: np.asarray(values[name], dtype=float) for name in names}
        shapes = {name: array.shape for name, array in arrays.items() if array.ndim}
        if len(set(shapes.values())) > 1:
            found = ", ".join(f"{name} has shape {shape}" for name, shape in shapes.items())
            raise ValueError(f"{quoted} needs numbers or arrays of one shape (time along the "
                             f"last axis); {found}")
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
        checked, to relative ``tolerance``, at one all-negative and one all-positive seeded
        parameter vector with magnitudes between 0.5 and 2, so that ``abs``, ``positive``
        and powers of parameters show. Parameter values in ``values`` are ignored.

        Raises
        ------
        ConfigError
            If the expression is not linear in its parameters: model functions are
            identified by least squares.
        """
        if not tolerance > 0:
            raise ValueError(f"tolerance must be positive, got {tolerance}")
        parameters = self._parameters
        zero = dict.fromkeys(parameters, 0.0)

        def at(theta: Mapping[str, float]) -> FloatArray:
            return self.evaluate({**values, **theta}, smoother=smoother)

        constant = at(zero)
        generator = np.random.default_rng(_LINEARITY_SEED)
        with np.errstate(all="ignore"):
            regressors = {name: at({**zero, name: 1.0}) - constant for name in parameters}
            for sign in (-1.0, 1.0) if parameters else ():
                magnitudes = generator.uniform(0.5, 2.0, len(parameters))
                theta = dict(zip(parameters, sign * magnitudes.astype(float), strict=True))
                actual = at(theta)
                terms = [theta[name] * regressors[name] for name in parameters]
                predicted = constant + sum(terms)
                scale = np.abs(actual) + np.abs(constant) + sum(np.abs(term) for term in terms)
                agree = np.isclose(actual, predicted, rtol=0.0, atol=0.0, equal_nan=True)
                agree |= np.abs(actual - predicted) <= tolerance * scale
                if not np.all(agree):
                    raise ConfigError(
                        f"{self.field}: {_quote(self.text)} is not linear in its parameters "
                        f"{', '.join(p for p in parameters if p in self.parameters_used)}; model "
                        "functions must be linear in their parameters so that least squares "
                        "can identify them"
                    )
        return constant, regressors
