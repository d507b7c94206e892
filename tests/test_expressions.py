"""Model-function expressions: values, refusals, safety and linear decomposition."""

from __future__ import annotations

import ast
import builtins
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from dpfdi.errors import ConfigError
from dpfdi.expressions import MAXIMUM_DEPTH, MAXIMUM_LENGTH, Expression
from dpfdi.identify import GaussianSmoother

FIELD = "groups[0].expression"
VARIABLES = ("x", "y", "v", "i")
PARAMETERS = ("a", "r")
X = np.array([-2.0, -0.5, 0.0, 0.25, 3.0])
Y = np.array([1.0, 2.0, 4.0, 0.5, 8.0])


def parse(text: str) -> Expression:
    return Expression.parse(text, variables=VARIABLES, parameters=PARAMETERS, field=FIELD)


def refusal(text: str) -> str:
    with pytest.raises(ConfigError) as caught:
        parse(text)
    message = str(caught.value)
    assert message.startswith(f"{FIELD}: {text!r} ") or len(text) > 80
    return message


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("x + y", lambda x, y: x + y),
        ("x - y", lambda x, y: x - y),
        ("x * y", lambda x, y: x * y),
        ("x / y", lambda x, y: x / y),
        ("y ** 2", lambda x, y: y**2),
        ("y ** 0.5", lambda x, y: np.sqrt(y)),
        ("y ** -8", lambda x, y: y**-8.0),
        ("-x", lambda x, y: -x),
        ("+x", lambda x, y: x),
        ("-y ** 2", lambda x, y: -(y**2)),
        ("x - y - 1", lambda x, y: (x - y) - 1),
        ("x / y / 2", lambda x, y: (x / y) / 2),
        ("x - y * 3 + 1", lambda x, y: x - 3 * y + 1),
        ("(x - y) * 3", lambda x, y: (x - y) * 3),
        ("2 ** 3 ** 2 + 0 * x", lambda x, y: 512.0 + 0 * x),
        ("abs(x)", lambda x, y: np.abs(x)),
        ("sqrt(y)", lambda x, y: np.sqrt(y)),
        ("exp(x)", lambda x, y: np.exp(x)),
        ("log(y)", lambda x, y: np.log(y)),
        ("sign(x)", lambda x, y: np.array([-1.0, -1.0, 0.0, 1.0, 1.0])),
        ("minimum(x, y)", lambda x, y: np.array([-2.0, -0.5, 0.0, 0.25, 3.0])),
        ("maximum(x, y)", lambda x, y: np.array([1.0, 2.0, 4.0, 0.5, 8.0])),
        ("positive(x)", lambda x, y: np.array([0.0, 0.0, 0.0, 0.25, 3.0])),
        ("negative(x)", lambda x, y: np.array([-2.0, -0.5, 0.0, 0.0, 0.0])),
        ("where_positive(x, y, -y)", lambda x, y: np.array([-1.0, -2.0, 4.0, 0.5, 8.0])),
        ("a * x + r", lambda x, y: 1.5 * x - 0.25),
        ("x +\n  y * 2", lambda x, y: x + 2 * y),
    ],
)
def test_operators_and_functions_compute_their_values(
    text: str, expected: Callable[[np.ndarray, np.ndarray], np.ndarray]
) -> None:
    result = parse(text).evaluate({"x": X, "y": Y, "a": 1.5, "r": -0.25})
    assert result.shape == X.shape
    np.testing.assert_allclose(result, expected(X, Y), rtol=1e-12)


def test_numbers_are_broadcast_over_the_arrays() -> None:
    expression = parse("x * y + 1")
    np.testing.assert_array_equal(expression.evaluate({"x": X, "y": 2.0}), 2 * X + 1)
    scalar = expression.evaluate({"x": 3.0, "y": 2.0})
    assert scalar.shape == ()
    assert float(scalar) == 7.0


def test_result_does_not_alias_the_input() -> None:
    values = X.copy()
    result = parse("x").evaluate({"x": values})
    result[0] = 99.0
    assert values[0] == -2.0


def test_arrays_of_different_lengths_are_refused() -> None:
    with pytest.raises(ValueError, match="x has shape"):
        parse("x + y").evaluate({"x": X, "y": Y[:3]})


def test_missing_values_are_named() -> None:
    with pytest.raises(ConfigError, match="needs values for a, y"):
        parse("a * x + y").evaluate({"x": X})


def test_invalid_operations_give_nan_and_inf_without_warnings() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = parse("log(x) + 1 / (x - 3) + sqrt(x)").evaluate({"x": X})
        tower = parse("x ** 2 ** 2 ** 2 ** 2 ** 2").evaluate({"x": 2.0})
    assert np.isnan(result[:2]).all()
    assert np.isneginf(result[2])
    assert np.isinf(result[4])
    assert np.isposinf(tower)


@pytest.fixture
def smoother() -> GaussianSmoother:
    return GaussianSmoother(width=0.3, sample_rate=10.0)


def test_smooth_and_derivative_use_the_smoother(smoother: GaussianSmoother) -> None:
    t = np.arange(0.0, 10.0, 0.1)
    inner = slice(smoother.margin, -smoother.margin)
    values = {"x": t, "y": t**2}
    slope = parse("derivative(3 * x)").evaluate(values, smoother=smoother)
    np.testing.assert_allclose(slope[inner], 3.0, rtol=1e-9)
    speed = parse("derivative(y)").evaluate(values, smoother=smoother)
    np.testing.assert_allclose(speed[inner], 2 * t[inner], atol=1e-3)
    np.testing.assert_array_equal(speed, smoother.derivative(t**2))
    ramp = parse("smooth(x)").evaluate(values, smoother=smoother)
    np.testing.assert_allclose(ramp[inner], t[inner], atol=1e-9)
    constant = parse("smooth(2) + derivative(5) + 0 * x").evaluate(values, smoother=smoother)
    np.testing.assert_allclose(constant, 2.0, atol=1e-12)


def test_smooth_without_a_smoother_is_a_clear_error() -> None:
    expression = parse("a * derivative(x)")
    assert expression.needs_smoother
    assert not parse("a * x").needs_smoother
    with pytest.raises(ValueError, match="uses smooth or derivative, which need a smoother"):
        expression.evaluate({"x": X, "a": 1.0})


def test_properties_describe_the_expression() -> None:
    expression = parse("a*smooth(v*i) - r*smooth(i**2)")
    assert expression.text == "a*smooth(v*i) - r*smooth(i**2)"
    assert expression.variables_used == frozenset({"v", "i"})
    assert expression.parameters_used == frozenset({"a", "r"})
    assert expression.field == FIELD
    assert repr(expression) == "Expression('a*smooth(v*i) - r*smooth(i**2)')"


@pytest.mark.parametrize(
    ("text", "construct"),
    [
        ("x.__class__", "uses attribute access, which is not allowed; expressions may use"),
        ("x[0]", "uses a subscript, which is not allowed"),
        ("x[1:]", "uses a subscript, which is not allowed"),
        ("lambda: x", "uses a lambda, which is not allowed"),
        ("[x for x in y]", "uses a comprehension, which is not allowed"),
        ("abs(x for x in y)", "uses a comprehension, which is not allowed"),
        ("'volt'", "uses a string, which is not allowed"),
        ("b'volt'", "uses bytes, which is not allowed"),
        ("f'{x}'", "uses an f-string, which is not allowed"),
        ("abs(x=1)", "passes a keyword argument to abs, which is not allowed"),
        ("cos(x)", "calls the unknown function 'cos'; the functions are abs, derivative, exp"),
        ("abs(x)(y)", "uses a call of something other than a function name"),
        ("x < y", "uses a comparison, which is not allowed"),
        ("x == 1", "uses a comparison, which is not allowed"),
        ("x and y", "uses a boolean operator (and, or), which is not allowed"),
        ("not x", "uses the operator not, which is not allowed"),
        ("x if y else 1", "uses a conditional expression (if ... else), which is not allowed"),
        ("x % 2", "uses the operator %, which is not allowed"),
        ("x // 2", "uses the operator //, which is not allowed"),
        ("x ^ 2", "uses the operator ^ (** is the power), which is not allowed"),
        ("~x", "uses the operator ~, which is not allowed"),
        ("(x, y)", "uses a tuple, list, set or dictionary, which is not allowed"),
        ("{x: 1}", "uses a tuple, list, set or dictionary, which is not allowed"),
        ("abs(*x)", "uses a starred argument, which is not allowed"),
        ("True", "uses True or False, which is not allowed"),
        ("None", "uses the constant None, which is not allowed"),
        ("2j * x", "uses the constant 2j, which is not allowed"),
        ("1e999 * x", "uses a number too large for floating point"),
        ("abs(x, y)", "calls abs with 2 arguments; abs takes 1 argument"),
        ("minimum(x)", "calls minimum with 1 arguments; minimum takes 2 arguments"),
        ("x ** 9", "raises to the power 9; a number after ** may be at most 8 in magnitude"),
        ("x ** -9", "raises to the power 9; a number after ** may be at most 8 in magnitude"),
        ("9 ** 9 ** 9", "raises to the power 9; a number after ** may be at most 8"),
        ("x ** 1e300", "raises to the power 1e+300; a number after ** may be at most 8"),
        ("x ** " + "9" * 40, "raises to the power of a huge number"),
        ("x + * 2", "is not a valid expression (invalid syntax at column 5)"),
        ("abs(x", "is not a valid expression ('(' was never closed at column 4)"),
        ("x +\n y +", "is not a valid expression (invalid syntax at line 2, column 5)"),
        ("", "is empty; expressions may use numbers"),
        ("   ", "is empty; expressions may use numbers"),
    ],
)
def test_forbidden_constructs_are_refused_naming_field_and_construct(
    text: str, construct: str
) -> None:
    assert construct in refusal(text)


def test_unknown_names_list_the_known_ones() -> None:
    message = refusal("q * x")
    assert message.endswith(
        "uses the unknown name 'q'; the instruments are i, v, x, y and the parameters are a, r"
    )
    with pytest.raises(ConfigError, match="did you mean 'armature_current'"):
        Expression.parse("armature_curent", variables=["armature_current"])


def test_unknown_names_say_when_nothing_of_a_kind_is_declared() -> None:
    with pytest.raises(ConfigError, match="the instruments are x and there are no parameters"):
        Expression.parse("y", variables=["x"])


def test_text_longer_than_the_limit_is_refused() -> None:
    longest = "x" + "+x" * ((MAXIMUM_LENGTH - 1) // 2)
    assert len(longest) <= MAXIMUM_LENGTH
    assert float(parse(longest).evaluate({"x": 1.0})) == (MAXIMUM_LENGTH + 1) // 2
    message = refusal(longest + "+x")
    assert f"is {len(longest) + 2} characters long; the limit is {MAXIMUM_LENGTH}" in message


def test_nesting_deeper_than_the_limit_is_refused() -> None:
    def nested(levels: int) -> str:
        return "abs(" * levels + "x" + ")" * levels

    assert float(parse(nested(MAXIMUM_DEPTH - 1)).evaluate({"x": -2.0})) == 2.0
    assert f"nests operations more than {MAXIMUM_DEPTH} levels deep" in refusal(
        nested(MAXIMUM_DEPTH)
    )
    assert "levels deep" in refusal("-" * 1000 + "x")
    assert "too many nested parentheses" in refusal("(" * 300 + "x" + ")" * 300)


@pytest.mark.parametrize(
    "text",
    [
        "__import__('os')",
        "__import__('os').system('true')",
        "().__class__",
        "().__class__.__bases__[0].__subclasses__()",
        "open",
        "open('/etc/passwd')",
        "eval('1')",
        "exec('x = 1')",
        "compile('1', 'f', 'eval')",
        "getattr(x, 'real')",
        "globals()",
        "__builtins__",
        "type(x)",
        "print",
    ],
)
def test_no_python_builtin_is_reachable(text: str) -> None:
    message = refusal(text)
    assert "not allowed" in message or "unknown" in message


def test_text_is_only_ever_compiled_to_a_syntax_tree(
    monkeypatch: pytest.MonkeyPatch, smoother: GaussianSmoother
) -> None:
    real_compile = builtins.compile
    compiled: list[int] = []

    def only_syntax_trees(*arguments: Any, **keywords: Any) -> Any:
        flags = keywords.get("flags", arguments[3] if len(arguments) > 3 else 0)
        assert flags & ast.PyCF_ONLY_AST, "expression text compiled to code"
        compiled.append(flags)
        return real_compile(*arguments, **keywords)

    def forbidden(*arguments: Any, **keywords: Any) -> Any:
        raise AssertionError("eval or exec called")

    monkeypatch.setattr(builtins, "compile", only_syntax_trees)
    monkeypatch.setattr(builtins, "eval", forbidden)
    monkeypatch.setattr(builtins, "exec", forbidden)
    expression = parse("a*smooth(v*i) - r*derivative(i**2) + abs(v)")
    t = np.linspace(0.0, 5.0, 50)
    expression.evaluate({"v": t, "i": t, "a": 1.0, "r": 2.0}, smoother=smoother)
    expression.linear_decomposition({"v": t, "i": t}, smoother=smoother)
    assert compiled


def test_names_declared_twice_are_refused() -> None:
    with pytest.raises(ConfigError, match="x declared both as instrument and parameter"):
        Expression.parse("x", variables=["x"], parameters=["x"])


def test_text_must_be_a_string() -> None:
    with pytest.raises(ConfigError, match=r"^expression: expected the expression as text"):
        Expression.parse(3, variables=["x"])  # type: ignore[arg-type]


def test_linear_decomposition_matches_a_direct_computation(smoother: GaussianSmoother) -> None:
    generator = np.random.default_rng(7)
    voltage = 200 + 20 * generator.standard_normal(300)
    current = 50 + 5 * generator.standard_normal(300)
    expression = parse("a*smooth(v*i) - r*smooth(i**2)")
    constant, regressors = expression.linear_decomposition(
        {"v": voltage, "i": current, "a": 123.0}, smoother=smoother
    )
    np.testing.assert_array_equal(constant, np.zeros(300))
    assert list(regressors) == ["a", "r"]
    np.testing.assert_allclose(regressors["a"], smoother.smooth(voltage * current), rtol=1e-12)
    np.testing.assert_allclose(regressors["r"], -smoother.smooth(current**2), rtol=1e-12)
    values = {"v": voltage, "i": current, "a": 0.8, "r": 0.05}
    direct = expression.evaluate(values, smoother=smoother)
    rebuilt = constant + 0.8 * regressors["a"] + 0.05 * regressors["r"]
    np.testing.assert_allclose(rebuilt, direct, rtol=1e-10)


def test_linear_decomposition_keeps_the_parameter_free_part() -> None:
    expression = Expression.parse(
        "x / 2 + a * y + b * log(y) - 3", variables=["x", "y"], parameters=["b", "unused", "a"]
    )
    constant, regressors = expression.linear_decomposition({"x": X, "y": Y})
    np.testing.assert_allclose(constant, X / 2 - 3)
    assert list(regressors) == ["b", "unused", "a"]
    np.testing.assert_allclose(regressors["a"], Y)
    np.testing.assert_allclose(regressors["b"], np.log(Y))
    np.testing.assert_array_equal(regressors["unused"], np.zeros(X.size))


def test_an_expression_without_parameters_is_its_own_constant_part() -> None:
    expression = Expression.parse("x * y", variables=["x", "y"])
    constant, regressors = expression.linear_decomposition({"x": X, "y": Y})
    np.testing.assert_array_equal(constant, X * Y)
    assert regressors == {}


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("a*r*x", "a, r"),
        ("exp(a)*x", "a"),
        ("abs(a)*x", "a"),
        ("positive(a)*x", "a"),
        ("a**2*x", "a"),
        ("x/a + r", "a, r"),
        ("sqrt(a)*x", "a"),
        ("where_positive(a, x, y)", "a"),
    ],
)
def test_expressions_not_linear_in_their_parameters_are_refused(text: str, named: str) -> None:
    with pytest.raises(ConfigError) as caught:
        parse(text).linear_decomposition({"x": X, "y": Y})
    assert str(caught.value) == (
        f"{FIELD}: {text!r} is not linear in its parameters {named}; model functions must be "
        "linear in their parameters so that least squares can identify them"
    )


def test_tolerance_must_be_positive() -> None:
    with pytest.raises(ValueError, match="tolerance must be positive"):
        parse("a * x").linear_decomposition({"x": X}, tolerance=0.0)
