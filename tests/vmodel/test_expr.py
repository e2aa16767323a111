"""vmodel.expr: the whitelisted grammar, its boolean and robustness semantics, and rtamt as the oracle.

Expected values come from numpy written out in the test, from brute-force loops over the samples,
or from rtamt's discrete-time offline STL monitor -- never from this module's own output.
"""
from __future__ import annotations

import builtins

import numpy as np
import pytest
from support.stl_oracle import rtamt_robustness

from mbd.errors import AssessmentError, ExpressionError
from vmodel.expr import always, eventually, parse_expression, sample_period

T10 = np.arange(10) * 0.1


# ---------------------------------------------------------------------------------------------
# grammar and normalized text


@pytest.mark.parametrize("text, normalized", [
    ("v-v_ref", "v - v_ref"),
    ("abs( v - v_ref )<1", "abs(v - v_ref) < 1"),
    ("0 <= u <= 1", "0 <= u and u <= 1"),
    ("a < b < c <= 4", "a < b and b < c and c <= 4"),
    ("-(x+y)*2 < 3 or not (a>1 and b<2)", "-(x + y) * 2 < 3 or not (a > 1 and b < 2)"),
    ("a - (b - c) > 0", "a - (b - c) > 0"),
    ("(a - b) - c > 0", "a - b - c > 0"),
    ("a / (b * c) >= 1", "a / (b * c) >= 1"),
    ("+x != --y", "x != --y"),
    ("x < 1 or y < 2 and z < 3", "x < 1 or y < 2 and z < 3"),
    ("(x < 1 or y < 2) and z < 3", "(x < 1 or y < 2) and z < 3"),
    ("not not x == 1.5", "not not x == 1.5"),
    ("always(eventually(x>0,0,0.5), 1, 2.5)", "always(eventually(x > 0, 0, 0.5), 1, 2.5)"),
    ("min(x, y, 1e-3) < max(x, 2)", "min(x, y, 0.001) < max(x, 2)"),
    ("True", "True"),
    ("x > 0 and False", "x > 0 and False"),
    ("  speed  ", "speed"),
])
def test_normalized_text_round_trips(text: str, normalized: str) -> None:
    e = parse_expression(text)
    assert str(e) == normalized
    assert e.text == text
    again = parse_expression(str(e))
    assert again == e and str(again) == normalized


def test_names_predicate_and_horizon() -> None:
    e = parse_expression("always(abs(v - v_ref) < tol, 0, 5) or eventually(always(b > 0, 1, 2), 0.5, 3)")
    assert e.names == frozenset({"v", "v_ref", "tol", "b"})
    assert e.is_predicate
    assert e.horizon == pytest.approx(max(5.0, 3.0 + 2.0))
    n = parse_expression("v - v_ref")
    assert not n.is_predicate and n.horizon == 0.0 and n.names == {"v", "v_ref"}


def test_builders_equal_parsed() -> None:
    phi = parse_expression("x > 1")
    assert always(phi, 0, 2.5) == parse_expression("always(x > 1, 0, 2.5)")
    assert eventually(always(phi, 0, 1), 0.5, 2) == parse_expression("eventually(always(x > 1, 0, 1), 0.5, 2)")
    with pytest.raises(ExpressionError):
        always(parse_expression("x"), 0, 1)
    with pytest.raises(ExpressionError):
        eventually(phi, 2, 1)
    with pytest.raises(ExpressionError):
        eventually(phi, -1, 1)


@pytest.mark.parametrize("text, column", [
    ("x and y < 1", 1),                   # and/or need conditions
    ("x < 1 or y", 10),
    ("not x", 5),
    ("(x < 1) + 2", 2),                   # arithmetic needs numbers
    ("-(x < 1)", 3),
    ("abs(x < 1) > 0", 5),
    ("min(x, y > 1) < 0", 8),
    ("(x < 1) < 2", 2),                   # comparisons need numbers
    ("True == 1", 1),
    ("always(x, 0, 1)", 8),               # always/eventually need a condition
    ("always(x < 1, 2, 1)", 15),          # a <= b
    ("always(x < 1, -1, 2)", 15),         # non-negative literals only
    ("always(x < 1, a, 2)", 15),
    ("always(x < 1, True, 2)", 15),
    ("always(x < 1, 0, 1e999)", 18),
    ("always(x < 1, 0)", 1),
    ("eventually(x < 1, 0, 1, 2)", 1),
    ("min(x) < 1", 1),
    ("abs(x, y) < 1", 1),
    ("abs(x=1) < 1", 7),
    ("abs(*x) < 1", 5),
    ("abs < 1", 1),                       # function names are not signals
    ("x < 1e999", 5),
])
def test_type_and_arity_errors(text: str, column: int) -> None:
    with pytest.raises(ExpressionError) as info:
        parse_expression(text)
    assert info.value.column == column
    assert info.value.text == text


REFUSED = [
    "__import__('os')",
    "__import__('os').system('true')",
    "os.system",
    "os.system('echo pwned')",
    "v.real",
    "v[0]",
    "v[0:2]",
    "(lambda: 1)()",
    "lambda: 1",
    '"a"',
    "b'a'",
    "f'{v}'",
    "v ** 2",
    "v % 2",
    "v // 2",
    "v @ w",
    "v & w",
    "~v",
    "eval('1')",
    "exec('1')",
    "open('x')",
    "getattr(v, 'real')",
    "__builtins__",
    "_private > 1",
    "__class__",
    "[v for v in w]",
    "(v := 1)",
    "v if w else 1",
    "v is None",
    "v in w",
    "None",
    "1j",
    "...",
    "{1: 2}",
    "(1, 2)",
    "[1]",
    "x <",
    "x = 1",
    "x; y",
    "",
    "   ",
    "x\0",
    "(" * 300 + "x" + ")" * 300,
    "-" * 20000 + "x",
]


@pytest.mark.parametrize("text", REFUSED)
def test_refused(text: str) -> None:
    with pytest.raises(ExpressionError):
        parse_expression(text)


def test_refusal_columns_point_at_the_construct() -> None:
    cases = {"x + os.path": 5, "1 < v[0]": 5, "x < 1 and __import__('os') > 0": 11, "x < 'a'": 5,
             " v.real": 2, "abs(x) < 1 and y ** 2 > 0": 16, "x <": 4}
    for text, column in cases.items():
        with pytest.raises(ExpressionError) as info:
            parse_expression(text)
        assert info.value.column == column, text


def test_non_string_refused() -> None:
    with pytest.raises(ExpressionError):
        parse_expression(3)  # type: ignore[arg-type]


def test_parsing_and_evaluating_execute_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    imports: list[str] = []
    called: list[str] = []
    refused: list[str] = []
    real_import = builtins.__import__

    def spy_import(name, *args, **kwargs):
        imports.append(name)
        return real_import(name, *args, **kwargs)

    def forbidden(what):
        def f(*args, **kwargs):
            called.append(what)
            raise AssertionError(f"{what} called")
        return f

    # the windowed min/max come from scipy.ndimage, imported on first use; importing scipy runs
    # exec itself (run alone, this test would see scipy's import, not the expression's code)
    import scipy.ndimage  # noqa: F401

    env = {"x": np.linspace(-1, 1, 10), "y": np.linspace(1, -1, 10)}
    e = parse_expression("always(abs(x - y) * 2 / 3 < max(x, 0.5) or not x >= y, 0, 0.3)")
    for name in ("eval", "exec", "open"):
        monkeypatch.setattr(builtins, name, forbidden(name))
    monkeypatch.setattr(builtins, "__import__", spy_import)   # last: monkeypatch itself imports
    for text in REFUSED:
        try:
            parse_expression(text)
        except ExpressionError:
            refused.append(text)
    parse_imports = list(imports)
    e.value(env, T10)
    e.robustness(env, T10)
    monkeypatch.undo()
    assert refused == REFUSED
    assert parse_imports == [] and called == []
    # numpy imports its own helpers lazily from C (dtype names); nothing else may be imported.
    assert {name.split(".")[0] for name in imports} <= {"numpy", "scipy"}


# ---------------------------------------------------------------------------------------------
# boolean and robustness semantics against numpy


def _env(rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    return {"x": rng.normal(size=n), "y": rng.normal(size=n), "z": np.round(rng.normal(size=n) * 2) / 2}


def test_numeric_value() -> None:
    rng = np.random.default_rng(1)
    env = _env(rng, 10)
    x, y, z = env["x"], env["y"], env["z"]
    got = parse_expression("abs(x) * 2 + min(x, y, 0.5) / max(z, 3) - -y").value(env, T10)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, np.abs(x) * 2 + np.minimum(np.minimum(x, y), 0.5) / np.maximum(z, 3) + y)
    const = parse_expression("1 + 2 * 3").value(env, T10)
    np.testing.assert_array_equal(const, np.full(10, 7.0))


@pytest.mark.parametrize("op, value, rob", [
    ("<", np.less, lambda a, b: b - a), ("<=", np.less_equal, lambda a, b: b - a),
    (">", np.greater, lambda a, b: a - b), (">=", np.greater_equal, lambda a, b: a - b),
    ("==", np.equal, lambda a, b: -np.abs(a - b)), ("!=", np.not_equal, lambda a, b: np.abs(a - b)),
])
def test_comparison_semantics(op, value, rob) -> None:
    rng = np.random.default_rng(2)
    env = _env(rng, 10)
    a, b = env["z"], 2 * env["y"] + 0.5
    env["w"] = np.round(b * 2) / 2                 # ties with z, so == and the strict cases matter
    for rhs, bval in (("2 * y + 0.5", b), ("w", env["w"]), ("0.5", np.full(10, 0.5))):
        e = parse_expression(f"z {op} {rhs}")
        got_v, got_r = e.value(env, T10), e.robustness(env, T10)
        assert got_v.dtype == bool and got_r.dtype == np.float64
        np.testing.assert_array_equal(got_v, value(a, bval))
        np.testing.assert_array_equal(got_r, rob(a, bval))


def test_boolean_connectives() -> None:
    rng = np.random.default_rng(3)
    env = _env(rng, 10)
    x, y, z = env["x"], env["y"], env["z"]
    e = parse_expression("x < 0.2 and (y >= -0.1 or not z > 0)")
    np.testing.assert_array_equal(e.value(env, T10), (x < 0.2) & ((y >= -0.1) | ~(z > 0)))
    np.testing.assert_array_equal(e.robustness(env, T10), np.minimum(0.2 - x, np.maximum(y + 0.1, -z)))
    np.testing.assert_array_equal(parse_expression("True").robustness(env, T10), np.full(10, np.inf))
    np.testing.assert_array_equal(parse_expression("x > 0 and False").value(env, T10), np.zeros(10, bool))
    np.testing.assert_array_equal(parse_expression("not False").robustness(env, T10), np.full(10, np.inf))


def test_chain_is_conjunction() -> None:
    u = np.array([-0.5, 0.0, 0.25, 1.0, 1.5])
    t = np.arange(5.0)
    e = parse_expression("0 <= u <= 1")
    np.testing.assert_array_equal(e.value({"u": u}, t), (0 <= u) & (u <= 1))
    np.testing.assert_array_equal(e.robustness({"u": u}, t), np.minimum(u, 1 - u))


def test_strict_comparison_at_the_boundary_is_false_with_robustness_zero() -> None:
    x = np.array([0.5, 1.0, 0.5])
    t = np.arange(3.0)
    e = parse_expression("x < 1")
    np.testing.assert_array_equal(e.value({"x": x}, t), [True, False, True])
    np.testing.assert_array_equal(e.robustness({"x": x}, t), [0.5, 0.0, 0.5])
    a = parse_expression("always(x < 1, 0, 2)")
    assert not a.value({"x": x}, t)[0] and a.robustness({"x": x}, t)[0] == 0.0


def test_nan_is_false_with_robustness_minus_inf() -> None:
    x = np.array([0.0, np.nan, 2.0])
    t = np.arange(3.0)
    for op in ("<", "<=", ">", ">=", "==", "!="):
        e = parse_expression(f"x {op} 1")
        assert not e.value({"x": x}, t)[1]
        assert e.robustness({"x": x}, t)[1] == -np.inf
    inf = {"x": np.array([np.inf, np.inf]), "y": np.array([np.inf, -np.inf])}
    for op, truth in (("<", [False, False]), ("<=", [True, False]), ("==", [True, False]), ("!=", [False, True])):
        e = parse_expression(f"x {op} y")               # equal infinities are on the boundary
        np.testing.assert_array_equal(e.value(inf, t[:2]), truth)
        assert e.robustness(inf, t[:2])[0] == 0.0
    e = parse_expression("x / 0 < 1")                       # 0/0 = nan, 2/0 = inf
    np.testing.assert_array_equal(e.value({"x": x}, t), [False, False, False])
    np.testing.assert_array_equal(e.robustness({"x": x}, t), [-np.inf, -np.inf, -np.inf])


def _brute_window(x: np.ndarray, t: np.ndarray, a: float, b: float, reduce, empty):
    """For each sample, reduce over the samples with time in [t_i + a, t_i + b] (the existing ones)."""
    out = []
    for ti in t:
        inside = [xj for xj, tj in zip(x, t) if ti + a - 1e-9 <= tj <= ti + b + 1e-9]
        out.append(reduce(inside) if inside else empty)
    return np.array(out)


def test_temporal_operators_against_brute_force() -> None:
    rng = np.random.default_rng(4)
    for _ in range(60):
        n = int(rng.integers(1, 40)) + 1
        dt = float(rng.choice([0.001, 0.01, 0.1, 0.25, 1.0]))
        t = np.arange(n) * dt + float(rng.choice([0.0, 3.0]))
        env = _env(rng, n)
        ka = int(rng.integers(0, n + 3))
        kb = ka + int(rng.integers(0, n + 3))
        a, b = ka * dt, kb * dt
        phi = parse_expression("x < 0.3 or y > 1")
        r, v = phi.robustness(env, t), phi.value(env, t)
        for op, red_r, red_v, er, evv in (("always", min, all, np.inf, True), ("eventually", max, any, -np.inf, False)):
            e = parse_expression(f"{op}(x < 0.3 or y > 1, {a!r}, {b!r})")
            np.testing.assert_array_equal(e.robustness(env, t), _brute_window(r, t, a, b, red_r, er))
            np.testing.assert_array_equal(e.value(env, t), _brute_window(v, t, a, b, red_v, evv).astype(bool))


def test_window_bounds_between_samples() -> None:
    # [0.05, 0.25] at 0.1 s holds the samples at +0.1 and +0.2.
    t = np.arange(6) * 0.1
    x = np.array([5.0, 4.0, 3.0, 2.0, 1.0, 0.0])
    e = parse_expression("always(x > 0, 0.05, 0.25)")
    np.testing.assert_array_equal(e.robustness({"x": x}, t), [3.0, 2.0, 1.0, 0.0, 0.0, np.inf])


def test_value_of_temporal_is_boolean_not_robustness_sign() -> None:
    t = np.arange(4.0)
    x = np.array([1.0, 1.0, 0.0, 0.0])
    e = parse_expression("eventually(x < 0, 0, 1)")     # x < 0 never holds; its robustness peaks at 0
    np.testing.assert_array_equal(e.value({"x": x}, t), [False] * 4)
    np.testing.assert_array_equal(e.robustness({"x": x}, t), [-1.0, 0.0, 0.0, 0.0])


# ---------------------------------------------------------------------------------------------
# evaluation errors


def test_missing_signal_is_named() -> None:
    with pytest.raises(AssessmentError, match="'v_ref'"):
        parse_expression("v - v_ref").value({"v": np.zeros(10)}, T10)


def test_signal_length_must_match_time() -> None:
    with pytest.raises(AssessmentError, match="shape"):
        parse_expression("v < 1").value({"v": np.zeros(9)}, T10)


def test_temporal_needs_uniform_time_but_pointwise_does_not() -> None:
    t = np.array([0.0, 0.1, 0.2, 0.35, 0.4])
    env = {"x": np.zeros(5)}
    np.testing.assert_array_equal(parse_expression("x < 1").value(env, t), np.ones(5, bool))
    with pytest.raises(AssessmentError, match="uniform"):
        parse_expression("always(x < 1, 0, 0.1)").value(env, t)
    with pytest.raises(AssessmentError, match="uniform"):
        sample_period(t)
    with pytest.raises(AssessmentError):
        parse_expression("always(x < 1, 0, 0.1)").robustness({"x": np.zeros(1)}, np.zeros(1))
    # rounding noise of k * dt is uniform
    assert sample_period(np.arange(1000) * 0.001 + 1e-13 * np.sin(np.arange(1000))) == pytest.approx(0.001)


def test_window_without_a_sample_is_an_error() -> None:
    with pytest.raises(AssessmentError, match="no sample"):
        parse_expression("always(x < 1, 0.02, 0.07)").value({"x": np.zeros(10)}, T10)


def test_robustness_of_a_number_is_refused() -> None:
    with pytest.raises(ExpressionError):
        parse_expression("x + 1").robustness({"x": np.zeros(10)}, T10)


# ---------------------------------------------------------------------------------------------
# rtamt, discrete-time offline, as the oracle
#
# rtamt's offline discrete-time monitor returns one value per input sample. A window
# [i + a, i + b] that runs past the last sample is cut to the samples that exist; one that starts
# past it gives +inf (always) or -inf (eventually). Its bounds must be whole multiples of the
# sampling period, which is why the campaign draws bounds as whole numbers of periods and writes
# them to rtamt in milliseconds. rtamt gives < and <= (and > and >=) the same robustness, like
# vmodel.expr; its != is spelled !==.


def _formulas(rng: np.random.Generator, n: int, dt_ms: int):
    """(mbd expression, rtamt spec) pairs with random constants and windows (some past the end)."""
    def window():
        ka = int(rng.integers(0, n + 2))
        kb = ka + int(rng.integers(0, n + 2))
        return ka * dt_ms / 1000, kb * dt_ms / 1000, f"[{ka * dt_ms}ms:{kb * dt_ms}ms]"
    c, d = (float(np.round(rng.normal(), 1)) for _ in range(2))
    (a1, b1, w1), (a2, b2, w2) = window(), window()
    return [
        (f"always(x < {c!r}, {a1!r}, {b1!r})", f"always{w1}(x < {c!r})"),
        (f"eventually(x >= {c!r}, {a1!r}, {b1!r})", f"eventually{w1}(x >= {c!r})"),
        (f"always(eventually(x > {c!r}, {a1!r}, {b1!r}), {a2!r}, {b2!r})",
         f"always{w2}(eventually{w1}(x > {c!r}))"),
        (f"eventually(always(x <= {c!r}, {a1!r}, {b1!r}), {a2!r}, {b2!r})",
         f"eventually{w2}(always{w1}(x <= {c!r}))"),
        (f"always(x <= {c!r} and y > {d!r}, {a1!r}, {b1!r})", f"always{w1}((x <= {c!r}) and (y > {d!r}))"),
        (f"eventually(x == {c!r} or not y < {d!r}, {a1!r}, {b1!r})",
         f"eventually{w1}((x == {c!r}) or not(y < {d!r}))"),
        (f"always(abs(x - 2 * y) <= {abs(c)!r} or x != {d!r}, {a1!r}, {b1!r})",
         f"always{w1}((abs(x - 2*y) <= {abs(c)!r}) or (x !== {d!r}))"),
        (f"x > {c!r} and eventually(y < {d!r}, {a2!r}, {b2!r})", f"(x > {c!r}) and (eventually{w2}(y < {d!r}))"),
    ]


def test_robustness_agrees_with_rtamt_on_random_traces() -> None:
    rng = np.random.default_rng(20240611)
    compared = 0
    for _ in range(300):
        n = int(rng.integers(1, 80)) + 1
        dt_ms = int(rng.choice([1, 10, 20, 50, 100, 250]))
        t = np.arange(n) * dt_ms / 1000
        # quantized values make ties, so == and the boundary cases are exercised
        env = {"x": np.round(rng.normal(size=n), 1), "y": rng.normal(size=n)}
        for ours, theirs in _formulas(rng, n, dt_ms):
            expected = rtamt_robustness(theirs, t, env, dt_ms)
            got = parse_expression(ours).robustness(env, t)
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12, err_msg=f"{ours} vs {theirs}")
            compared += 1
    assert compared == 300 * 8


def test_boolean_value_agrees_with_rtamt_where_robustness_is_not_zero() -> None:
    # Boolean semantics of always/eventually are all/any; where rtamt's robustness is non-zero its
    # sign decides the truth, and that must be our value.
    rng = np.random.default_rng(7)
    for _ in range(40):
        n = int(rng.integers(2, 60))
        dt_ms = int(rng.choice([10, 100]))
        t = np.arange(n) * dt_ms / 1000
        env = {"x": rng.normal(size=n), "y": rng.normal(size=n)}
        for ours, theirs in _formulas(rng, n, dt_ms):
            rob = rtamt_robustness(theirs, t, env, dt_ms)
            got = parse_expression(ours).value(env, t)
            decided = rob != 0
            np.testing.assert_array_equal(got[decided], rob[decided] > 0, err_msg=ours)
