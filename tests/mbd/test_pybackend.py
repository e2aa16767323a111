"""The Python backend (mbd/pybackend.py) against an independent reference interpreter.

The backend compiles a Program of step IR into one generated function and optimizes it on the way:
constants are hoisted, single-use pure values are folded into their user, time and continuous-state
reads are aliased, dead values are dropped from RK4 stages and constant subexpressions are folded
at compile time. None of that may change a result. The reference here is a deliberately naive
interpreter written in this file: it walks ``program.blocks`` in order and evaluates every op with
the generic ``mbd.fixpt`` wrappers (fixed point and single) or plain IEEE Python floats (all-double
ops), following the tick procedure of docs/simulation.md literally. Nothing from mbd/pybackend.py is
used except MATH_FUNCTIONS (the C99 semantics of the ``call`` op).
"""
from __future__ import annotations

import math
import re

import numpy as np
import pytest
import sympy as sp

from mbd import fixpt
from mbd.block import Block, Port
from mbd.blocks import (Abs, CompareToConstant, Constant, DataTypeConversion, DeadZone, Delay,
                        DiscreteIntegrator, Divide, Gain, Integrator, LogicalOperator, Lookup1D,
                        Lookup2D, MathFunction, MinMax, PiecewiseLinear, Product, RateTransition,
                        RelationalOperator, Relay, Saturation, Sign, Sine, Step, Sum, Switch,
                        UnitDelay)
from mbd.compiler import Rate
from mbd.diagram import Component, Diagram
from mbd.plant import SymbolicPlant
from mbd.fixpt import MATH_FUNCTIONS
from mbd.simulate import Simulator
from mbd.types import BOOLEAN, DOUBLE, DataType, fixdt

ROUNDINGS = ("floor", "ceiling", "zero", "nearest", "round", "convergent")
OVERFLOWS = ("saturate", "wrap")


# ===================================================================== the reference interpreter
def _zero(t: DataType):
    return 0.0 if t.is_float else 0


def _all_double(op) -> bool:
    return op.dst.type == DOUBLE and all(a.type == DOUBLE for a in op.args)


def _ieee_div(a: float, b: float) -> float:
    if b != 0.0:
        return a / b
    if a != a or a == 0.0:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


def _nan_min(a: float, b: float) -> float:
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


def _nan_max(a: float, b: float) -> float:
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


_CMP = {"==": lambda a, b: a == b, "!=": lambda a, b: a != b, "<": lambda a, b: a < b,
        "<=": lambda a, b: a <= b, ">": lambda a, b: a > b, ">=": lambda a, b: a >= b}
_DOUBLE_OPS = {"add": lambda a, b: a + b, "sub": lambda a, b: a - b, "mul": lambda a, b: a * b,
               "div": _ieee_div, "min": _nan_min, "max": _nan_max}
_FIXPT_BINARY = {"add": fixpt.add, "sub": fixpt.sub, "mul": fixpt.mul, "div": fixpt.div,
                 "min": fixpt.min_, "max": fixpt.max_}


def evaluate(op, env: dict, state_value, t: float):
    """The value of one op (docs/ir.md), from the values of its operands in ``env``."""
    k, at = op.kind, op.attrs
    args = [env[a.id] for a in op.args]
    T = op.dst.type
    if k == "const":
        return at["value"]
    if k == "param":
        return at["param"].stored
    if k == "time":
        return t
    if k == "state":
        return state_value(at["state"])
    if k == "input":
        raise AssertionError("models under test have no root inports")
    if k == "not":
        return 0 if args[0] else 1
    if k == "and":
        return 1 if (args[0] and args[1]) else 0
    if k == "or":
        return 1 if (args[0] or args[1]) else 0
    if k == "xor":
        return 1 if bool(args[0]) != bool(args[1]) else 0
    if k == "select":
        return args[1] if args[0] else args[2]
    if k == "cmp":
        if all(a.type == DOUBLE for a in op.args):
            return 1 if _CMP[at["op"]](args[0], args[1]) else 0
        return fixpt.compare(at["op"], args[0], op.args[0].type, args[1], op.args[1].type)
    if k == "call":
        r = MATH_FUNCTIONS[at["func"]](*args)
        return r if T == DOUBLE else fixpt.convert(r, DOUBLE, T, "nearest", "saturate")
    if k == "lookup1d":
        f = fixpt.interpolator1d(op.args[0].type, at["bp"], at["bp_type"], at["table"],
                                 at["table_type"], T, at["rnd"])
        return f(args[0])
    if k == "lookup2d":
        f = fixpt.interpolator2d(op.args[0].type, op.args[1].type, at["bpx"], at["bpx_type"],
                                 at["bpy"], at["bpy_type"], at["table"], at["table_type"], T, at["rnd"])
        return f(args[0], args[1])
    rnd, ovf = at["rnd"], at["ovf"]
    if _all_double(op):
        if k == "convert":
            return args[0]
        if k in _DOUBLE_OPS:
            return _DOUBLE_OPS[k](args[0], args[1])
        if k == "neg":
            return -args[0]
        if k == "abs":
            return abs(args[0])
        if k == "shift":
            return args[0] * 2.0 ** at["n"]
        raise AssertionError(f"unhandled double op {k}")
    ta = op.args[0].type
    if k == "convert":
        return fixpt.convert(args[0], ta, T, rnd, ovf)
    if k in _FIXPT_BINARY:
        return _FIXPT_BINARY[k](args[0], ta, args[1], op.args[1].type, T, rnd, ovf)
    if k == "neg":
        return fixpt.neg(args[0], ta, T, rnd, ovf)
    if k == "abs":
        return fixpt.abs_(args[0], ta, T, rnd, ovf)
    if k == "shift":
        return fixpt.shift(args[0], ta, at["n"], T, rnd, ovf)
    raise AssertionError(f"unhandled op {k}")


def reference_run(program, n_ticks: int):
    """Run ``program`` for ticks 0..n_ticks exactly as docs/simulation.md describes.

    Returns (logs, final states): one list of stored values per logged signal, and the stored
    value of every state in ``program.states`` order."""
    tick = program.base_tick
    blocks = program.blocks
    rate_ticks = [program.rate_ticks(r) for r in program.rates]
    cont_blocks = [c for c in blocks if c.rate.is_continuous]
    cstates = program.continuous_states
    states = {s.id: s.init for s in program.states}
    env: dict = {}

    def run_ops(ops, env, state_value, t, commits=None, derivs=None, t_major=None):
        for op in ops:
            if op.kind == "update":
                commits.append((op.attrs["state"].id, env[op.args[0].id]))
            elif op.kind == "derivative":
                derivs[op.attrs["state"].id] = env[op.args[0].id]
            elif op.kind == "time" and op.attrs.get("major") and t_major is not None:
                # a discontinuous source reads the major-step (tick) time in every solver stage
                env[op.dst.id] = t_major
            else:
                env[op.dst.id] = evaluate(op, env, state_value, t)

    current = lambda s: states[s.id]  # noqa: E731
    # before a block's first hit its outputs are 0; constant blocks run once, before tick 0
    for c in blocks:
        if not c.rate.is_constant:
            for op in c.output_ops:
                env[op.dst.id] = _zero(op.dst.type)
    for c in blocks:
        if c.rate.is_constant:
            run_ops(c.output_ops, env, current, 0.0)

    logs = [[] for _ in program.signals]
    for k in range(n_ticks + 1):
        t = float(k * tick)
        due = [k >= off and (k - off) % per == 0 for per, off in rate_ticks]
        # 1. outputs of the due blocks, in the sorted order; then logging
        for c in blocks:
            if c.rate.is_continuous or (c.rate.is_discrete and due[c.rate.index]):
                run_ops(c.output_ops, env, current, t)
        for log, sig in zip(logs, program.signals):
            log.append(env[sig.var.id])
        if k == n_ticks:
            break
        # 2. discrete updates, committed together at the end of each due rate group
        for ri in range(len(rate_ticks)):
            if not due[ri]:
                continue
            commits: list = []
            for c in blocks:
                if c.rate == Rate.discrete(ri):
                    run_ops(c.update_ops, env, current, t, commits=commits)
            for sid, value in commits:
                states[sid] = value
        # 3. classical RK4 over the tick, discrete outputs held
        if cstates:
            h = float(tick)

            def derivatives(x: dict, ts: float, stage_env: dict, with_outputs: bool) -> dict:
                view = lambda s: x[s.id] if s.kind == "continuous" else states[s.id]  # noqa: E731
                d: dict = {}
                if with_outputs:
                    for c in cont_blocks:
                        run_ops(c.output_ops, stage_env, view, ts, t_major=t)
                for c in cont_blocks:
                    run_ops(c.derivative_ops, stage_env, view, ts, derivs=d, t_major=t)
                return d

            x1 = {s.id: states[s.id] for s in cstates}
            t_half = float((2 * k + 1) * tick / 2)
            t_next = float((k + 1) * tick)
            d1 = derivatives(x1, t, dict(env), False)        # at the tick's outputs
            x2 = {i: x1[i] + h / 2 * d1[i] for i in x1}
            d2 = derivatives(x2, t_half, dict(env), True)
            x3 = {i: x1[i] + h / 2 * d2[i] for i in x1}
            d3 = derivatives(x3, t_half, dict(env), True)
            x4 = {i: x1[i] + h * d3[i] for i in x1}
            d4 = derivatives(x4, t_next, dict(env), True)
            for i in x1:
                # x + h/6 (k1 + 2 k2 + 2 k3 + k4), associated as the backend writes it: bit-exact
                # equality needs one association, and this is the common textbook one
                states[i] = x1[i] + h / 6 * (d1[i] + 2.0 * (d2[i] + d3[i]) + d4[i])
    return logs, [states[s.id] for s in program.states]


# ===================================================================== comparison helpers
def _key(v):
    """Bit-exact identity of a stored value (floats by repr: -0.0 differs from 0.0; any NaN is NaN)."""
    if isinstance(v, (float, np.floating)):
        return ("f", repr(float(v)))
    return ("i", int(v))


def assert_same_run(sim: Simulator, t_end: float) -> int:
    """Run ``sim`` and the reference on ``sim.program``; every logged sample and every final state
    must be identical. Returns the number of values compared."""
    n = sim.n_ticks(t_end)
    res = sim.run(t_end)
    logs, finals = reference_run(sim.program, n)
    compared = 0
    for sig, ref in zip(sim.program.signals, logs):
        got = res.stored[sig.name]
        assert len(got) == n + 1
        got_k = [_key(v) for v in got]
        ref_k = [_key(v) for v in ref]
        if got_k != ref_k:
            i = next(j for j, (a, b) in enumerate(zip(got_k, ref_k)) if a != b)
            raise AssertionError(f"{sim.program.name} ({sim.mode}): signal {sig.name!r} "
                                 f"({sig.var.type.name}) differs first at tick {i}: generated "
                                 f"{got_k[i][1]}, reference {ref_k[i][1]}\n{sim.source}")
        compared += n + 1
    for s, ref in zip(sim.program.states, finals):
        got = res.final_states[f"{s.origin}/{s.name}"]
        assert _key(got) == _key(fixpt.real(ref, s.type)), f"final state {s!r}"
        compared += 1
    return compared


def loop_text(source: str) -> str:
    return source[source.index("    for k in range("):]


def bound_names(sim: Simulator, obj) -> list[str]:
    """Names under which the generated function sees ``obj`` (a closure it calls)."""
    return [name for name, v in sim.compiled.run.__globals__.items() if v is obj]


def count_calls(sim: Simulator, obj, t_end: float) -> int:
    """How many times one run of ``sim`` calls the closure ``obj``."""
    names = bound_names(sim, obj)
    assert names, "the generated code does not use this closure"
    calls = [0]

    def counted(*args):
        calls[0] += 1
        return obj(*args)

    ns = sim.compiled.run.__globals__
    try:
        for name in names:
            ns[name] = counted
        sim.run(t_end)
    finally:
        for name in names:
            ns[name] = obj
    return calls[0]


# ===================================================================== 1. random discrete diagrams
def _fresh_fixed(rng) -> DataType:
    word = int(rng.integers(8, 33))
    signed = bool(rng.integers(2))
    frac = int(rng.integers(-2, word + 3))
    return fixdt(signed, word, frac)




def _rand_value(rng, t: DataType) -> float:
    """A real value representable in ``t``: anywhere in its range, or a small one."""
    if t.is_bool:
        return float(rng.integers(2))
    if rng.random() < 0.5:
        q = int(rng.integers(t.min_stored, t.max_stored + 1))
    else:
        q = fixpt.quantize(float(rng.uniform(-4.0, 4.0)), t, "nearest", "saturate")
    return fixpt.real(q, t)


def _rand_distinct(rng, t: DataType, n: int) -> list[float]:
    """``n`` strictly increasing values on the grid of ``t``."""
    span = t.max_stored - t.min_stored
    if rng.random() < 0.5 and span > 64:
        centre = fixpt.quantize(0.0, t, "nearest", "saturate")
        lo = max(t.min_stored, centre - 40)
        hi = min(t.max_stored, lo + 80)
    else:
        lo, hi = t.min_stored, t.max_stored
    qs = sorted({int(v) for v in rng.integers(lo, hi + 1, size=4 * n)})
    if len(qs) < n:  # (the spans are >= 80 stored values: practically never)
        qs = sorted(set(qs) | set(range(lo, lo + n)))
    pick = sorted(rng.choice(len(qs), size=n, replace=False))
    return [fixpt.real(qs[i], t) for i in pick]


def _pick(rng, seq):
    return seq[int(rng.integers(len(seq)))]


class _Shift(Block):
    """``y = u * 2**n`` converted to ``dtype``: the IR's ``shift``, which no library block emits."""

    def __init__(self, n: int, dtype: DataType, rnd: str, ovf: str, name: str | None = None):
        super().__init__(name)
        self.n, self.rnd, self.ovf = n, rnd, ovf
        self.inputs = [Port("u")]
        self.outputs = [Port("y", dtype)]

    def output(self, b, u):
        return {"y": b.shift(u["u"], self.n, b.out_type("y"), self.rnd, self.ovf)}


def random_model(rng, index: int, period: tuple = (0.01, 0.0)) -> tuple[Diagram, int]:
    """A fixed-point controller at 10 ms inside a Component, a 30 ms (offset 10 ms) rate outside
    and continuous/constant sources; every loop is closed through a UnitDelay or a forward
    DiscreteIntegrator. Returns the model and its number of blocks."""
    m = Diagram(f"rand{index}")
    palette = [_fresh_fixed(rng) for _ in range(3)]

    def _rand_fixed(rng) -> DataType:
        """sfixW_EnF / ufixW_EnF, W in 8..32; half the time one of the model's three palette
        types, so that operands of equal types (and shared closures) are common too."""
        return _pick(rng, palette) if rng.random() < 0.5 else _fresh_fixed(rng)

    ext = [
        m.add(Sine(amplitude=float(rng.uniform(0.5, 50)), frequency_hz=float(rng.uniform(0.2, 3)),
                   phase=float(rng.uniform(-3, 3)), bias=float(rng.uniform(-5, 5))), "sine"),
        m.add(PiecewiseLinear([0.0, 0.7, 1.5, 2.4], [float(v) for v in rng.uniform(-20, 20, 4)]), "pwl"),
        m.add(Step(time=float(rng.integers(0, 200)) / 100, initial=float(rng.uniform(-3, 3)),
                   final=float(rng.uniform(-30, 30))), "step"),
        m.add(Constant(float(rng.uniform(-10, 10))), "cst"),
    ]
    c = m.add(Component("c", *period))
    slow = dict(sample_time=(0.03, 0.01))
    t_slow = _rand_fixed(rng)
    # the 30 ms group: samples the controller and feeds it back through a delay
    rt_slow = m.add(RateTransition(**slow), "rt_slow")
    g_slow = m.add(Gain(float(rng.uniform(-3, 3)), dtype=t_slow, rnd=_pick(rng, ROUNDINGS),
                        ovf=_pick(rng, OVERFLOWS), **slow), "g_slow")
    s_slow = m.add(Sum("+-", dtype=t_slow, rnd=_pick(rng, ROUNDINGS), ovf=_pick(rng, OVERFLOWS), **slow),
                   "s_slow")
    z_slow = m.add(UnitDelay(_rand_value(rng, t_slow), dtype=t_slow, **slow), "z_slow")
    rt_fast = m.add(RateTransition(sample_time=period), "rt_fast")
    m.connect(rt_slow, g_slow, s_slow.inp.u1)
    m.connect(ext[0], s_slow.inp.u2)
    m.connect(s_slow, z_slow, rt_fast)
    m.log(g_slow.out.y, name="g_slow")
    m.log(z_slow.out.y, name="z_slow")
    # a time source sampled at the slow rate, used by nothing but the log: its value is computed
    # at the hits (from t of that tick) and held in between
    st_slow = m.add(Step(float(rng.integers(1, 290)) / 100, _rand_value(rng, t_slow),
                         _rand_value(rng, t_slow), t_slow, **slow), "st_slow")
    m.log(st_slow.out.y, name="st_slow")
    sources = ext + [rt_fast]

    pool: list[tuple] = []          # (output port, data type) available inside the component
    for i in range(int(rng.integers(2, 4))):
        t = _rand_fixed(rng)
        port = c.inport(f"u{i}", t)
        m.connect(_pick(rng, sources), c.inp[f"u{i}"])
        pool.append((port.out.y, t))
    n_blocks = 0

    def add(block, t, *ports, numeric=False):
        """Add ``block``, drive ``ports`` from earlier signals, then offer its output."""
        nonlocal n_blocks
        c.add(block, f"b{n_blocks}")
        n_blocks += 1
        for p in ports:
            choices = [e for e in pool if not (numeric and e[1].is_bool)] or pool
            c.connect(_pick(rng, choices)[0], block.inp[p])
        pool.append((block.out.y, t))
        return block

    # loop breakers first: their outputs are usable by everything, their inputs are wired last
    delays = []
    for _ in range(int(rng.integers(1, 4))):
        t = _rand_fixed(rng)
        delays.append((add(UnitDelay(_rand_value(rng, t), dtype=t), t), t))
    for _ in range(int(rng.integers(0, 2))):
        t = _rand_fixed(rng)
        delays.append((add(Delay(int(rng.integers(2, 4)), _rand_value(rng, t), dtype=t), t), t))
    integrators = []
    if rng.random() < 0.7:
        t = _rand_fixed(rng)
        lo, hi = _rand_distinct(rng, t, 2)
        limits = (lo, hi) if rng.random() < 0.6 else (None, None)
        init = lo if limits[0] is not None else _rand_value(rng, t)
        integrators.append(add(DiscreteIntegrator(float(rng.uniform(-20, 20)), "forward", init, *limits,
                                                  dtype=t, rnd=_pick(rng, ROUNDINGS),
                                                  ovf=_pick(rng, OVERFLOWS)), t))

    kinds = ["const", "step", "gain", "sum", "product", "divide", "abs", "minmax", "saturation",
             "switch", "relop", "logic", "cmpconst", "lookup", "dtc", "math", "sign", "bintegrator",
             "shift", "lookup2", "deadzone", "relay"]
    for _ in range(int(rng.integers(6, 16))):
        kind = _pick(rng, kinds)
        t = _rand_fixed(rng)
        r, o = _pick(rng, ROUNDINGS), _pick(rng, OVERFLOWS)
        if kind == "const":
            add(Constant(_rand_value(rng, t), t, tunable=bool(rng.integers(2))), t)
        elif kind == "step":
            add(Step(float(rng.integers(0, 250)) / 100, _rand_value(rng, t), _rand_value(rng, t), t), t)
        elif kind == "gain":
            k = float(rng.uniform(-8, 8)) or 1.0
            add(Gain(k, t, rnd=r, ovf=o, tunable=bool(rng.integers(2))), t, "u")
        elif kind == "sum":
            signs = _pick(rng, ["++", "+-", "-+", "+++", "-", "+-+"])
            acc = _rand_fixed(rng) if rng.random() < 0.5 else None
            add(Sum(signs, t, acc, rnd=r, ovf=o), t, *[f"u{i + 1}" for i in range(len(signs))])
        elif kind == "product":
            ops = _pick(rng, ["**", "*/", "/", "*", "**/"])
            add(Product(ops, t, rnd=r, ovf=o), t, *[f"u{i + 1}" for i in range(len(ops))])
        elif kind == "divide":
            add(Divide(t, rnd=r, ovf=o), t, "u1", "u2")
        elif kind == "abs":
            add(Abs(t, rnd=r, ovf=o), t, "u")
        elif kind == "minmax":
            n = int(rng.integers(2, 4))
            add(MinMax(_pick(rng, ["min", "max"]), n, t, rnd=r, ovf=o), t, *[f"u{i + 1}" for i in range(n)])
        elif kind == "saturation":
            lo, hi = sorted((_rand_value(rng, t), _rand_value(rng, t)))
            add(Saturation(lo, hi, t, rnd=r), t, "u")
        elif kind == "switch":
            crit = _pick(rng, [">=", ">", "!=0"])
            add(Switch(float(rng.uniform(-5, 5)), crit, t, rnd=r, ovf=o), t, "u1", "u2", "u3")
        elif kind == "relop":
            add(RelationalOperator(_pick(rng, ["==", "!=", "<", "<=", ">", ">="])), BOOLEAN, "u1", "u2")
        elif kind == "logic":
            op = _pick(rng, ["AND", "OR", "NAND", "NOR", "XOR", "NOT"])
            n = 1 if op == "NOT" else int(rng.integers(2, 4))
            add(LogicalOperator(op, n), BOOLEAN, *(["u"] if op == "NOT" else [f"u{i + 1}" for i in range(n)]))
        elif kind == "cmpconst":
            op = _pick(rng, ["==", "!=", "<", "<=", ">", ">="])
            add(CompareToConstant(op, float(rng.uniform(-5, 5))), BOOLEAN, "u")
        elif kind == "lookup":
            src, st = _pick(rng, [e for e in pool if not e[1].is_bool] or pool)
            if st.is_bool:
                continue
            n = int(rng.integers(2, 6))
            tt = _rand_fixed(rng)
            b = add(Lookup1D(_rand_distinct(rng, st, n), [_rand_value(rng, tt) for _ in range(n)],
                             bp_type=st, table_type=tt, dtype=t, rnd=r), t)
            c.connect(src, b.inp.u)
        elif kind == "dtc":
            tb = BOOLEAN if rng.random() < 0.15 else t
            add(DataTypeConversion(tb, rnd=r, ovf=o), tb, "u")
        elif kind == "math":
            func = _pick(rng, ["sin", "cos", "atan", "tanh", "sqrt", "exp", "log"])
            add(MathFunction(func, dtype=t, rnd=r, ovf=o), t, "u", numeric=True)
        elif kind == "sign":
            add(Sign(t), t, "u")
        elif kind == "bintegrator":
            add(DiscreteIntegrator(float(rng.uniform(-20, 20)), "backward", _rand_value(rng, t),
                                   dtype=t, rnd=r, ovf=o), t, "u")
        elif kind == "shift":
            src, st = _pick(rng, pool)
            out = st if (rng.random() < 0.5 and not st.is_bool) else t
            b = add(_Shift(int(rng.integers(-6, 7)), out, r, o), out)
            c.connect(src, b.inp.u)
        elif kind == "lookup2":
            numeric = [e for e in pool if not e[1].is_bool]
            if not numeric:
                continue
            (sx, tx), (sy, ty) = _pick(rng, numeric), _pick(rng, numeric)
            nx, ny = int(rng.integers(2, 4)), int(rng.integers(2, 4))
            tt = _rand_fixed(rng)
            table = [[_rand_value(rng, tt) for _ in range(ny)] for _ in range(nx)]
            b = add(Lookup2D(_rand_distinct(rng, tx, nx), _rand_distinct(rng, ty, ny), table,
                             bpx_type=tx, bpy_type=ty, table_type=tt, dtype=t, rnd=r), t)
            c.connect(sx, b.inp.u1)
            c.connect(sy, b.inp.u2)
        elif kind == "deadzone":
            src, st = _pick(rng, pool)
            if st.is_bool:
                continue
            lo, hi = sorted((_rand_value(rng, st), _rand_value(rng, st)))
            b = add(DeadZone(lo, hi, t, rnd=r, ovf=o), t)
            c.connect(src, b.inp.u)
        elif kind == "relay":
            on, off = sorted((float(rng.uniform(-5, 5)), float(rng.uniform(-5, 5))), reverse=True)
            add(Relay(on, off, _rand_value(rng, t), _rand_value(rng, t), t), t, "u")
    # close the loops
    for z, t in delays:
        src, st = _pick(rng, pool)
        if st != t:
            dtc = c.add(DataTypeConversion(t, rnd=_pick(rng, ROUNDINGS), ovf=_pick(rng, OVERFLOWS)),
                        f"to_{z.name}")
            c.connect(src, dtc)
            src = dtc.out.y
        c.connect(src, z)
    for integ in integrators:
        c.connect(_pick(rng, pool)[0], integ)
    # outputs: one to the slow group, one logged at the top
    for j in range(2):
        ref, t = _pick(rng, pool)
        c.outport(f"y{j}", t)
        c.connect(ref, c.children[f"y{j}"])
    # the RateTransition inherits y0's type (double in float mode); when y0 is a compile-time
    # constant, the slow blocks must still read 0 before their first hit
    m.connect(c.out.y0, rt_slow)
    m.log(c.out.y1, name="y1")
    # log every signal of every third model, a random half otherwise: unlogged single-use values
    # are what the folding works on
    share = 1.0 if index % 3 == 0 else 0.5
    for j, (ref, _) in enumerate(pool):
        if rng.random() < share:
            c.log(ref, name=f"s{j}")
    return m, n_blocks


def test_random_fixed_point_diagrams_match_the_reference_in_fixed_and_float_mode():
    rng = np.random.default_rng(7)
    n_models, ticks, compared, blocks = 0, 0, 0, 0
    for i in range(50):
        model, nb = random_model(rng, i)
        blocks += nb
        for mode in ("fixed", "float"):
            sim = Simulator(model, mode=mode)
            compared += assert_same_run(sim, 3.0)
            ticks += sim.n_ticks(3.0) + 1
        n_models += 1
    assert n_models == 50 and compared > 50 * 2 * 301
    print(f"\n{n_models} diagrams ({blocks} component blocks), {ticks} ticks, {compared} values compared")


def test_random_diagrams_with_the_component_at_an_offset_match_the_reference():
    # the same generator with the component at 20 ms offset 10 ms, 30 ms offset 20 ms or 10 ms
    rng = np.random.default_rng(11)
    for i in range(30):
        period = [(0.02, 0.01), (0.03, 0.02), (0.01, 0.0)][i % 3]
        model, _ = random_model(rng, i, period)
        for mode in ("fixed", "float"):
            assert_same_run(Simulator(model, mode=mode), 1.2)


# ===================================================================== IEEE and boolean corners
class _Sequence(Block):
    """A double source: ``values[i]`` from ``t = i * period`` on (held after the last). Built from
    time comparisons and selects of constants only, so any double value (-0.0, inf, NaN) comes out
    exactly, and nothing folds."""

    time_dependent = True

    def __init__(self, values, period: float, name: str | None = None):
        super().__init__(name)
        self.values, self.period = list(values), period
        self.outputs = [Port("y", DOUBLE)]

    def output(self, b, u):
        now = b.time()
        y = b.const_stored(self.values[0], DOUBLE)
        for i, v in enumerate(self.values[1:], start=1):
            edge = b.const_stored((i - 0.5) * self.period, DOUBLE)
            y = b.select(b.cmp(">=", now, edge), b.const_stored(v, DOUBLE), y)
        return {"y": y}


SPECIAL = [1.0, -1.0, 0.0, -0.0, math.inf, -math.inf, math.nan, 2.5]


def _special_model(folded: bool) -> Diagram:
    """Every pair of special doubles through the double ops, once from sequences (computed in the
    loop) and once from constants (computed at compile time by the folding)."""
    d = Diagram("special_folded" if folded else "special")
    n = len(SPECIAL)
    if folded:
        # constants are finite, so the specials are made by folded divisions; the constants are
        # continuous, so without the folding all of this would be computed at every tick
        one = d.add(Constant(1.0, sample_time=0), "one")
        zero = d.add(Constant(0.0, sample_time=0), "zero")
        nzero = d.add(Gain(-1.0), "nzero")
        d.connect(zero, nzero)
        inf, nan = d.add(Divide(), "inf"), d.add(Divide(), "nan")
        d.connect(one, inf.inp.u1)
        d.connect(zero, inf.inp.u2)
        d.connect(zero, nan.inp.u1)
        d.connect(zero, nan.inp.u2)
        ninf = d.add(Gain(-1.0), "ninf")
        d.connect(inf, ninf)
        pairs = [(one, nzero), (nzero, nzero), (inf, nzero), (nan, one), (one, nan), (ninf, inf),
                 (zero, nzero), (nzero, zero), (ninf, nan)]
    else:
        a = d.add(_Sequence(SPECIAL, 0.01), "a")
        b = d.add(_Sequence(SPECIAL, 0.01 * n), "b")     # with a: every pair within n*n ticks
        pairs = [(a, b), (b, a)]
    for i, (a, b) in enumerate(pairs):
        blocks = {
            "div": Divide(), "mul": Product("**"), "sub": Sum("+-"), "add": Sum("++"), "neg": Sum("-"),
            "min": MinMax("min"), "max": MinMax("max"), "abs": Abs(),
            "lt": RelationalOperator("<"), "ge": RelationalOperator(">="), "eq": RelationalOperator("=="),
            "ne": RelationalOperator("!="), "and": LogicalOperator("AND"), "or": LogicalOperator("OR"),
            "xor": LogicalOperator("XOR"), "nor": LogicalOperator("NOR"), "not": LogicalOperator("NOT"),
            "sw": Switch(0.0, ">="), "swnz": Switch(0.0, "!=0"), "sign": Sign(),
            "atan2": MathFunction("atan2"), "pow": MathFunction("pow"), "log": MathFunction("log"),
            "sqrt": MathFunction("sqrt"), "exp": MathFunction("exp"), "sin": MathFunction("sin"),
            "fix": DataTypeConversion("sfix16_En4", "nearest", "wrap"),
            "fixs": DataTypeConversion("ufix8_En2", "ceiling", "saturate"),
            "single": DataTypeConversion("single", "nearest"), "bool": DataTypeConversion("boolean"),
            "lut": Lookup1D([-1.0, 0.0, 2.0], [3.0, -1.0, 0.5], dtype="double"),
            "sat": Saturation(-1.5, 2.0), "dz": DeadZone(-0.5, 0.5),
        }
        for key, blk in blocks.items():
            blk = d.add(blk, f"{key}{i}")
            ins = [p.name for p in blk.inputs]
            srcs = [a, b, a][:len(ins)] if key not in ("sw", "swnz") else [a, b, b]
            for p, src in zip(ins, srcs):
                d.connect(src, blk.inp[p])
            d.log(blk.out.y, name=f"{key}{i}")
    return d


@pytest.mark.parametrize("folded", [False, True], ids=["in the loop", "folded"])
def test_ieee_and_boolean_corner_cases_match_the_reference(folded):
    # div by +-0 (inf with the sign of both operands, NaN for 0/0), min/max with NaN, -0.0, inf
    # through every comparison and logical op, float -> fixed conversion of inf and NaN
    # diagnostics off: with them on, an op that saturates (inf -> fixed) is left unfolded, to be
    # counted at every hit (mbd.diagnostics)
    sim = Simulator(_special_model(folded), diagnostics="off" if folded else "record")
    assert assert_same_run(sim, 0.7) > 0
    if folded:  # the folding computed them all: no operation is left, in the loop or before it
        assert not re.search(r"\b_f(\d+|div0)\(", sim.source), sim.source
        assert any(c.rate.is_continuous for c in sim.program.blocks)


# ===================================================================== 2. continuous closed loop
def _cruise_plant(name: str = "plant", sin_grade: bool = True) -> SymbolicPlant:
    """dv/dt = (F - drag v|v|)/mass - g sin(grade) (or - g grade, with ``sin_grade=False``)."""
    v, x, F, grade = sp.symbols("v x F grade")
    mass, drag, g = sp.symbols("mass drag g")
    slope = sp.sin(grade) if sin_grade else grade
    return SymbolicPlant(states=[v, x], inputs=[F, grade],
                         outputs={"v": v, "x": x, "drag_force": drag * v * sp.Abs(v)},
                         params={mass: 1200.0, drag: 0.4, g: 9.81},
                         f=[(F - drag * v * sp.Abs(v)) / mass - g * slope, v],
                         x0=[1.5, 0.0], name=name)


def closed_loop_model() -> Diagram:
    """A fixed-point PI speed controller at 10 ms around a nonlinear sympy plant, a limited
    Integrator on the tracking error, time sources read at the RK4 stage times, a dead continuous
    value (logged, feeds no derivative) and a 30 ms (offset 10 ms) sampler of the plant."""
    m = Diagram("loop")
    plant = m.add(_cruise_plant())
    ref = m.add(PiecewiseLinear([0.0, 0.4, 1.2, 1.6, 2.5], [1.5, 4.0, 4.0, 2.0, 3.0]), "ref")
    grade = m.add(Sine(amplitude=0.05, frequency_hz=1.7, phase=0.3), "grade")
    gust = m.add(PiecewiseLinear([0.0, 0.7, 0.75, 1.9], [0.0, 0.0, 400.0, -150.0]), "gust")

    c = m.add(Component("ctrl", 0.01))
    r_in, v_in = c.inport("ref", "sfix16_En10"), c.inport("v", "sfix16_En10")
    err = c.add(Sum("+-", dtype="sfix16_En10", rnd="nearest"), "err")
    kp = c.add(Gain(900.0, dtype="sfix16_E1", rnd="nearest"), "kp")
    ki = c.add(DiscreteIntegrator(300.0, lower=-8000.0, upper=8000.0, dtype="sfix16_E1"), "ki")
    tot = c.add(Sum("++", dtype="sfix16_E1"), "tot")
    sat = c.add(Saturation(-6000.0, 6000.0), "sat")
    c.outport("F", "sfix16_E1")
    c.connect(r_in, err.inp.u1)
    c.connect(v_in, err.inp.u2)
    c.connect(err, kp, tot.inp.u1)
    c.connect(err, ki, tot.inp.u2)
    c.connect(tot, sat, c.children["F"])

    force = m.add(Sum("++"), "force")              # continuous: held controller output + gust
    m.connect(c.out.F, force.inp.u1)
    m.connect(gust, force.inp.u2)
    m.connect(force, plant.inp.F)
    m.connect(grade, plant.inp.grade)
    m.connect(ref, c.inp.ref)
    m.connect(plant.out.v, c.inp.v)

    e_c = m.add(Sum("+-"), "e_c")
    m.connect(ref, e_c.inp.u1)
    m.connect(plant.out.v, e_c.inp.u2)
    iae = m.add(Integrator(0.0, lower=-0.4, upper=0.6), "iae")
    m.connect(e_c, iae)
    power = m.add(MathFunction("atan"), "power")   # dead in the RK4 stages: only logged
    m.connect(plant.out.drag_force, power)
    sampler = m.add(UnitDelay(0.0, sample_time=(0.03, 0.01)), "sampler")
    m.connect(iae, sampler)

    m.log(plant.out.v, name="v")
    m.log(plant.out.x, name="x")
    m.log(c.out.F, name="F")
    m.log(iae.out.y, name="iae")
    m.log(power.out.y, name="power")
    m.log(sampler.out.y, name="sampled")
    m.log(force.out.y, name="force")
    return m


@pytest.mark.parametrize("dt", [None, 0.002])
@pytest.mark.parametrize("mode", ["fixed", "float"])
def test_closed_loop_rk4_is_bit_identical_to_the_reference(mode, dt):
    sim = Simulator(closed_loop_model(), mode=mode, dt=dt)
    assert sim.program.continuous_states
    compared = assert_same_run(sim, 2.5)
    res = sim.run(2.5)
    assert np.ptp(res["F"]) > 0 and np.ptp(res["iae"]) > 0        # the loop does something
    assert compared >= 7 * (sim.n_ticks(2.5) + 1)
    # the continuous value that feeds no derivative is computed once per tick, not in the stages
    n = sim.n_ticks(2.5)
    assert count_calls(sim, MATH_FUNCTIONS["atan"], 2.5) == n + 1
    # stage 1 reuses the tick's outputs, stages 2-4 re-evaluate: the grade Sine's sin runs at every
    # tick and in 3 stages per step, the plant's own sin(grade) (a derivative) in all 4 stages
    assert count_calls(sim, MATH_FUNCTIONS["sin"], 2.5) == (n + 1) + 3 * n + 4 * n


def test_stage_times_come_from_the_tick_count():
    # dx/dt = t: RK4 integrates a polynomial of degree <= 3 exactly, so x(t) = t^2/2 up to rounding;
    # accumulating the stage times (t + h/2) instead of (2k+1)h/2 would drift from the reference
    d = Diagram("ramp")
    clock = d.add(PiecewiseLinear([0.0, 100.0], [0.0, 100.0]), "clock")
    x = d.add(Integrator(0.0), "x")
    d.connect(clock, x)
    d.log(x.out.y, name="x")
    sim = Simulator(d, dt=0.001)
    assert assert_same_run(sim, 1.0) == 1001 + 1
    res = sim.run(1.0)
    np.testing.assert_allclose(res["x"], res.time ** 2 / 2, rtol=0, atol=1e-12)


# ===================================================================== 3. constant folding
GRADE = 0.5   # PiecewiseLinear([-1, 0], [1.5, 0.5]) is exactly 0.5 for every t >= 0


def _grade_model(source: str, rate: str) -> Diagram:
    """A cruise plant whose grade input is sin(0.25 * g), with g a Constant (``source="const"``)
    or a PiecewiseLinear that equals it from t = 0 on (``"pwl"``); the chain runs at the constant
    rate or, with ``rate="continuous"``, at every tick and RK4 stage unless it is folded."""
    m = Diagram(f"grade_{source}_{rate}")
    plant = m.add(_cruise_plant(sin_grade=False))
    if source == "const":
        g = m.add(Constant(GRADE, sample_time=0 if rate == "continuous" else None), "g")
    else:
        g = m.add(PiecewiseLinear([-1.0, 0.0], [GRADE + 1.0, GRADE]), "g")
    scale = m.add(Gain(0.25), "scale")
    sin = m.add(MathFunction("sin"), "sin")
    m.connect(g, scale, sin, plant.inp.grade)
    c = m.add(Component("ctrl", 0.01))
    v_in = c.inport("v", "sfix16_En10")
    kp = c.add(Gain(-500.0, dtype="sfix16_E1"), "kp")
    c.outport("F", "sfix16_E1")
    c.connect(v_in, kp, c.children["F"])
    m.connect(plant.out.v, c.inp.v)
    m.connect(c.out.F, plant.inp.F)
    m.log(plant.out.v, name="v")
    m.log(plant.out.x, name="x")
    m.log(sin.out.y, name="grade")
    return m


@pytest.mark.parametrize("rate", ["constant", "continuous"])
def test_a_constant_chain_is_folded_out_of_the_loop_without_changing_the_trajectory(rate):
    folded = Simulator(_grade_model("const", rate), mode="fixed", dt=0.005)
    live = Simulator(_grade_model("pwl", rate), mode="fixed", dt=0.005)
    assert (rate == "continuous") == any(c.rate.is_continuous and c.path.endswith("/sin")
                                         for c in folded.program.blocks)
    # both against the reference, and against each other, bit for bit
    assert_same_run(folded, 2.0)
    assert_same_run(live, 2.0)
    a, b = folded.run(2.0), live.run(2.0)
    for name in ("v", "x", "grade"):
        assert [_key(v) for v in a.stored[name]] == [_key(v) for v in b.stored[name]], name
    assert a.stored["grade"][0] == math.sin(0.25 * GRADE)
    # the sine of the constant is computed at compile time: no call to it, in the loop or before;
    # from the PiecewiseLinear it is computed in the loop (so the check can fail)
    sin = MATH_FUNCTIONS["sin"]
    assert not any(f"{n}(" in folded.source for n in bound_names(folded, sin)), folded.source
    assert any(f"{n}(" in loop_text(live.source) for n in bound_names(live, sin))
    assert count_calls(live, sin, 2.0) > 0


def test_a_plant_whose_input_is_constant_evaluates_its_sin_at_compile_time():
    # the plant's own sin(grade) has a constant operand once the grade is a Constant
    m = Diagram("const_grade")
    plant = m.add(_cruise_plant())
    m.connect(m.add(Constant(0.1), "grade"), plant.inp.grade)
    m.connect(m.add(Step(0.5, 0.0, 800.0), "F"), plant.inp.F)
    m.log(plant.out.v, name="v")
    sim = Simulator(m, dt=0.01)
    assert_same_run(sim, 1.5)
    assert not any(f"{n}(" in sim.source for n in bound_names(sim, MATH_FUNCTIONS["sin"]))


# ===================================================================== 4. nothing is computed twice
def _shared_model() -> Diagram:
    """Pure values with two users, and single-use values whose user names them more than once
    (a double min/max spells its operands three times, a double division its divisor twice)."""
    m = Diagram("shared")
    s1 = m.add(Sine(amplitude=2.0, frequency_hz=1.0), "s1")
    s2 = m.add(Sine(amplitude=3.0, frequency_hz=2.0, phase=0.5), "s2")
    s3 = m.add(Sine(amplitude=0.5, frequency_hz=3.0, bias=0.1), "s3")
    two = m.add(Gain(3.0), "two_users_a")
    ab = m.add(Abs(), "two_users_b")
    m.connect(s1, two)
    m.connect(s1, ab)
    lo = m.add(MinMax("min"), "min")
    m.connect(s2, lo.inp.u1)
    m.connect(m.add(Constant(0.25), "c"), lo.inp.u2)
    q = m.add(Divide(), "div")
    m.connect(m.add(Constant(1.0), "one"), q.inp.u1)
    m.connect(s3, q.inp.u2)
    for blk in (two, ab, lo, q):
        m.log(blk.out.y, name=blk.name)
    # the same in fixed point: a product used twice, at a discrete rate
    c = m.add(Component("ctrl", 0.01))
    u = c.inport("u", "sfix16_En8")
    g = c.add(Gain(1.375, dtype="sfix32_En12", rnd="round", ovf="wrap"), "g")
    z = c.add(UnitDelay(0.0, dtype="sfix32_En12"), "z")
    acc = c.add(Sum("++", dtype="sfix32_En12"), "acc")
    c.outport("y", "sfix32_En12")
    c.connect(u, g, z)
    c.connect(g, acc.inp.u1)
    c.connect(z, acc.inp.u2)
    c.connect(acc, c.children["y"])
    m.connect(s1, c.inp.u)
    m.log(c.out.y, name="y")
    return m


def test_a_shared_or_repeated_value_is_computed_once():
    sim = Simulator(_shared_model(), mode="fixed")
    assert_same_run(sim, 1.0)
    n = sim.n_ticks(1.0) + 1
    sin = MATH_FUNCTIONS["sin"]
    names = bound_names(sim, sin)
    # three sines, each written once (folding one into both users, or into a min that names its
    # operand three times, would write it more often) and called once per tick
    assert sum(sim.source.count(f"{name}(") for name in names) == 3, sim.source
    assert count_calls(sim, sin, 1.0) == 3 * n
    # the fixed-point product with two users: one call of its closure per hit
    (mul,) = [op for c in sim.program.blocks if c.path == "shared/ctrl/g" for op in c.output_ops
              if op.kind == "mul"]
    closure = fixpt.multiplier(mul.args[0].type, mul.args[1].type, mul.dst.type,
                               mul.attrs["rnd"], mul.attrs["ovf"])
    assert sum(sim.source.count(f"{name}(") for name in bound_names(sim, closure)) == 1
    assert count_calls(sim, closure, 1.0) == n


# ===================================================================== 5. empty if blocks
def test_a_rate_group_whose_outputs_are_all_dead_still_compiles():
    m = Diagram("dead")
    sine = m.add(Sine(), "sine")
    # 30 ms: only a dead value; 50 ms: only a folded constant chain; 20 ms: a delay whose output
    # nobody reads (its update still runs); plus a live signal and a continuous state
    dead = m.add(Gain(2.0, sample_time=0.03), "dead")
    m.connect(sine, dead)
    folded = m.add(Gain(2.0, sample_time=0.05), "folded")
    m.connect(m.add(Constant(1.0), "one"), folded)
    z = m.add(UnitDelay(0.0, sample_time=0.02), "z")
    m.connect(sine, z)
    c = m.add(Component("ctrl", 0.04))
    c.inport("u", "sfix16_En8")
    k = c.add(Constant(3.0, "int8"), "k")
    c.outport("y", "int8")
    c.connect(k, c.children["y"])                  # the component's input is dead, its output unused
    m.connect(sine, c.inp.u)
    x = m.add(Integrator(0.0), "x")
    m.connect(sine, x)
    m.log(x.out.y, name="x")
    for mode in ("fixed", "float"):
        sim = Simulator(m, mode=mode, dt=0.01)
        assert "pass" in sim.source
        assert_same_run(sim, 0.5)


# ===================================================================== holds, names, block order
def test_outputs_are_zero_before_the_first_hit():
    # docs/simulation.md, One tick, 1.: a block at a rate with an offset outputs 0 until its first
    # hit, even when its value is a constant (hoisted) or folded from one (at HEAD both were wrong)
    d = Diagram("offset")
    k = d.add(Constant(5.0, sample_time=(0.03, 0.01)), "k")     # a const op
    g = d.add(Gain(3.0, sample_time=(0.03, 0.01)), "g")         # folded into one
    d.connect(d.add(Constant(2.0), "two"), g)
    d.log(k.out.y, name="k")
    d.log(g.out.y, name="g")
    sim = Simulator(d)
    assert reference_run(sim.program, 5)[0] == [[0.0] + [5.0] * 5, [0.0] + [6.0] * 5]
    assert_same_run(sim, 0.05)


def test_readers_of_an_offset_constant_see_zero_before_its_first_hit():
    d = Diagram("offset_readers")
    k = d.add(Constant(5.0, sample_time=(0.03, 0.01)), "k")
    g = d.add(Gain(2.0, sample_time=0), "g")                    # continuous reader
    rt = d.add(RateTransition(sample_time=0.01), "rt")          # reader at a faster rate
    d.connect(k, g)
    d.connect(k, rt)
    d.log(g.out.y, name="g")
    d.log(rt.out.y, name="rt")
    sim = Simulator(d)
    # k's first hit is tick 1. The continuous gain sees it at once; the 10 ms rate transition runs
    # before the slower k at a common tick (slow to fast, docs/simulation.md), so it sees 5 from tick 2
    assert reference_run(sim.program, 3)[0] == [[0.0, 10.0, 10.0, 10.0], [0.0, 0.0, 5.0, 5.0]]
    assert_same_run(sim, 0.03)                                  # generated: 10.0 and 5.0 at tick 0


@pytest.mark.parametrize("name", ["g:", "g\n            raise RuntimeError('code from a block name ran')"],
                         ids=["colon", "newline"])
def test_a_block_name_cannot_break_or_inject_into_the_generated_source(name):
    # block paths go into '# path' comments of the generated source (at HEAD unescaped: a newline
    # injected code, a trailing ':' made _fill_empty_blocks add a misplaced 'pass')
    from mbd.errors import MbdError
    d = Diagram("names")
    s = d.add(Sine(), "s")
    try:
        g = d.add(Gain(3.0, sample_time=0.01), name)
        z = d.add(UnitDelay(sample_time=0.01), "z")
        d.connect(s, g, z)
        d.log(z.out.y, name="z")
        sim = Simulator(d)
    except MbdError:
        return  # refusing the name, with a diagnostic, is a correct answer too
    assert_same_run(sim, 0.05)


def test_a_derivative_of_a_constant_input_is_folded_whatever_the_block_order():
    # the plant is sorted before its (continuous, constant) grade source; its derivative code runs
    # after every output, so sin(0.1) is still a compile-time constant (at HEAD it was not folded)
    m = Diagram("order")
    plant = m.add(_cruise_plant())
    m.connect(m.add(Constant(0.1, sample_time=0), "grade"), plant.inp.grade)
    m.connect(m.add(Step(0.5, 0.0, 800.0), "F"), plant.inp.F)
    m.log(plant.out.v, name="v")
    sim = Simulator(m, dt=0.01)
    assert [c.path for c in sim.program.blocks].index("order/plant") < \
        [c.path for c in sim.program.blocks].index("order/grade")
    assert_same_run(sim, 0.5)
    assert not any(f"{n}(" in sim.source for n in bound_names(sim, MATH_FUNCTIONS["sin"]))


def test_a_harness_block_can_read_a_component_output_in_float_mode():
    # the RateTransition inherits the component output's type: sfix16_En8, or double in float mode
    # (at HEAD float mode failed: "internal: output 'y' lowered as double, declared sfix16_En8")
    m = Diagram("harness")
    c = m.add(Component("ctrl", 0.01))
    k = c.add(Constant(1.5, "sfix16_En8"), "k")
    c.outport("y", "sfix16_En8")
    c.connect(k, c.children["y"])
    rt = m.add(RateTransition(sample_time=0.03), "rt")
    m.connect(c.out.y, rt)
    m.log(rt.out.y, name="y")
    assert_same_run(Simulator(m, mode="fixed"), 0.1)
    assert_same_run(Simulator(m, mode="float"), 0.1)


# ===================================================================== the tick plan, printed
def _passthrough_two_rates() -> Component:
    """An outport wired straight from an inport (10 ms) beside a 20 ms Gain brought back to
    10 ms: both outports are computed at 10 ms."""
    c = Component("pt", 0.01)
    a = c.inport("a", "sfix16_En8")
    direct = c.outport("direct", "sfix16_En8")
    slow = c.outport("slow", "sfix16_En8")
    down = c.add(RateTransition(0.02), "down")
    g = c.add(Gain(2.0, sample_time=0.02), "g")
    up = c.add(RateTransition(), "up")
    c.connect(a, direct)
    c.connect(a, down)
    c.connect(down, g)
    c.connect(g, up)
    c.connect(up, slow)
    return c


def test_a_component_step_returns_the_outports_of_its_rate_as_its_c_step_writes_them():
    from mbd.compiler import component_interface
    from mbd.pybackend import compile_component_step

    step = compile_component_step(component_interface(_passthrough_two_rates()).program)
    # the 10 ms step writes both outports (the 20 ms value through "up"); the 20 ms step writes
    # none, not even the inport's passthrough, which its 10 ms block computes
    assert step.outputs_of_rate == [["direct", "slow"], []]
    state = step.init()
    assert step.step(0, state, {"a": 256}) == {"direct": 256, "slow": 0}
    assert step.step(1, state, {"a": 256}) == {}
    # 2 * 1.0 computed at 20 ms comes back at the next 10 ms step (held between the rates)
    assert step.step(0, state, {"a": 512}) == {"direct": 512, "slow": 512}


def test_an_external_component_needs_a_step_function_for_every_rate_the_plan_calls():
    from mbd.compiler import compile_model
    from mbd.errors import SimulationError
    from mbd.pybackend import ExternalComponent, compile_simulation

    m = Diagram("ext")
    comp = m.add(_passthrough_two_rates(), "pt")
    m.connect(m.add(Constant(1.0, "sfix16_En8"), "one"), comp.inp.a)
    m.log(comp.out.direct, name="direct")
    p = compile_model(m, "fixed")
    with pytest.raises(SimulationError, match=r"ext/pt: the external implementation has no step function "
                                              r"for the rate\(s\) \[1\]"):
        compile_simulation(p, externals={"ext/pt": ExternalComponent([(0, lambda a: (a, a))],
                                                                     {0: ["direct", "slow"]})})
    with pytest.raises(SimulationError, match=r"ext/pt: the external step of rate 0 returns \['direct'\]"):
        compile_simulation(p, externals={"ext/pt": ExternalComponent(
            [(0, lambda a: (a,)), (1, lambda a: ())], {0: ["direct"], 1: []})})
    calls = []
    sim = compile_simulation(p, externals={"ext/pt": ExternalComponent(
        [(0, lambda a: calls.append(0) or (a, a)), (1, lambda a: calls.append(1) or ())],
        {0: ["direct", "slow"], 1: []})})
    logs, _ = sim.run(3)
    # ticks of 10 ms: the 20 ms step at ticks 0 and 2, after the 10 ms one (fastest first)
    assert calls == [0, 1, 0, 0, 1, 0]
    assert list(logs[0]) == [256] * 4


# ===================================================================== what a hand loop would print
def _bits(x: float) -> bytes:
    import struct

    return struct.pack("<d", x)


_SPECIALS = [0.0, -0.0, 1.5, -1.5, 5e-324, -5e-324, float("inf"), float("-inf"), float("nan"), -float("nan")]


def test_double_abs_is_fabs_bit_for_bit_without_a_call():
    import math

    from mbd.ir import Op, Var
    from mbd.pybackend import _Emitter
    from mbd.types import DOUBLE

    em = _Emitter()
    expr = em.expr(Op("abs", Var(2, DOUBLE), (Var(1, DOUBLE),), {"rnd": "nearest", "ovf": "saturate"}), ["x"],
                   "t", lambda s: "")
    assert "abs(" not in expr.replace("_fabs(", "")
    for x in _SPECIALS:
        got = eval(expr, dict(em.bindings, x=x))  # noqa: S307 - the backend's own expression
        assert _bits(got) == _bits(math.fabs(x)), (x, got)


def test_identity_operands_leave_the_other_operand_unchanged_bit_for_bit():
    # the table the constant folding relies on, checked against Python's IEEE arithmetic
    import operator

    from mbd.pybackend import _IDENTITIES

    ops = {"add": operator.add, "sub": operator.sub, "mul": operator.mul, "div": operator.truediv}
    for kind, cases in _IDENTITIES.items():
        for pos, ident in cases:
            for x in _SPECIALS:
                got = ops[kind](*((ident, x) if pos == 0 else (x, ident)))
                same = _bits(got) == _bits(x) or (got != got and x != x)  # NaN stays NaN
                assert same, (kind, pos, ident, x, got)
    # and a zero of the other sign is no identity: -0.0 + 0.0 is +0.0
    assert _bits(-0.0 + 0.0) != _bits(-0.0)


@pytest.mark.parametrize("num,den", [(1, 1000), (1, 3), (3, 7), (1, 1_000_000_000), (7, 10)])
def test_a_time_threshold_on_the_tick_count_agrees_with_the_time_comparison(num, den):
    import operator
    import random

    from mbd.pybackend import tick_threshold

    rnd = random.Random(num * 1000 + den)
    cmps = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge}
    for _ in range(300):
        k0 = rnd.randrange(0, 10**6)
        c = rnd.choice([k0 * num / den, (k0 + 0.5) * num / den, rnd.uniform(-1.0, 1e3), 0.0, -0.0,
                        float(k0) * 0.001, 5.0, 0.3])
        for cmp, fn in cmps.items():
            found = tick_threshold(cmp, c, num, den)
            assert found is not None
            op, K = found
            for k in range(max(0, K - 3), K + 4):
                assert (k >= K if op == ">=" else k < K) == fn(k * num / den, c), (cmp, c, num, den, k, K)
    assert tick_threshold("==", 1.0, 1, 1000) is None and tick_threshold("<", float("nan"), 1, 1000) is None
    assert tick_threshold(">=", 1e300, 1, 1000) is None


def test_the_generated_step_does_what_a_hand_loop_does_and_no_more():
    # the cruise loop: no time computed (the Step's switch compares the tick count), no
    # stage-time names, no abs() call, the throttle gain product once per tick, the level
    # grade's log filled once
    from models import cruise_control as cc

    sc = cc.SCENARIOS["set_speed_step"]
    src = Simulator(sc.build(), mode="float", dt=sc.dt).source
    loop = src.split("for k in range", 1)[1]
    assert not re.search(r"^\s*(t|t_h|t_1) = ", loop, re.M), loop
    assert "k >= 5000" in loop and "abs(" not in loop.replace("_fabs(", "")
    assert re.search(r"^    L3 = \[v\d+\] \* \(n_ticks \+ 1\)$", src, re.M) and "L3[k]" not in loop
    products = re.findall(r"(v\d+) = v\d+ \* v\d+$", loop, re.M)
    assert products, loop   # the throttle's gain, a stage-invariant value, stored once ...
    assert all(loop.count(f"{p} = ") == 1 for p in products)   # ... and never recomputed per stage
