"""The Python backend: the step IR compiled once into straight-line Python.

:func:`compile_simulation` turns a :class:`~mbd.compiler.Program` into one generated function that
runs the whole closed loop tick by tick (the procedure of ``docs/simulation.md``), with every
signal and state in a local variable. It is not a per-block interpreter: block boundaries vanish,
constants and calibrations are hoisted out of the loop, and RK4's four stages are unrolled.

Fixed-point and single-precision operations call the closures that ``mbd.fixpt``'s factories
return, bound once as locals, so their meaning comes from one place. Operations on doubles are
printed as Python float expressions, whose IEEE semantics are exactly those documented for the IR
(division by zero is IEEE's, never an exception).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

from mbd import fixpt
from mbd.compiler import BlockCode, Program
from mbd.ir import Op, State, Var
from mbd.types import BOOLEAN, DOUBLE, DataType

_CMP = {"==", "!=", "<", "<=", ">", ">="}
_INF = float("inf")


def _safe_exp(x: float) -> float:
    try:
        return math.exp(x)
    except OverflowError:
        return _INF


def _safe_unary(f: Callable[[float], float]) -> Callable[[float], float]:
    def g(x: float) -> float:
        try:
            return f(x)
        except (ValueError, OverflowError):
            return math.nan
    return g


def _safe_pow(a: float, b: float) -> float:
    try:
        return math.pow(a, b)
    except ValueError:
        return math.nan
    except OverflowError:
        return _INF


def _float_div(a: float, b: float) -> float:
    """IEEE division for a zero divisor: +-inf, or nan for 0/0."""
    if a != a or a == 0.0:
        return math.nan
    return math.copysign(_INF, a) * math.copysign(1.0, b)


#: float math functions as the generated code calls them (C99 <math.h> semantics: no exceptions)
MATH_FUNCTIONS: dict[str, Callable[..., float]] = {
    "sqrt": _safe_unary(math.sqrt), "exp": _safe_exp, "log": _safe_unary(math.log),
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "tanh": math.tanh, "atan": math.atan,
    "atan2": math.atan2, "pow": _safe_pow, "floor": math.floor, "ceil": math.ceil,
}


class _Emitter:
    """Prints ops as Python statements; collects the closures and constants they need."""

    def __init__(self) -> None:
        self.bindings: dict[str, Any] = {"_fdiv0": _float_div, "_INF": _INF, "_NAN": math.nan}
        self._fn_names: dict[tuple, str] = {}

    def bind(self, key: tuple, factory: Callable[[], Any]) -> str:
        name = self._fn_names.get(key)
        if name is None:
            name = f"_f{len(self._fn_names)}"
            self._fn_names[key] = name
            self.bindings[name] = factory()
        return name

    def op(self, op: Op, name: Callable[[Var], str], time: str, state: Callable[[State], str]) -> str | None:
        k, d, a = op.kind, op.dst, op.args
        if k == "update":
            return None  # handled by the caller (deferred to the end of the phase)
        if k == "derivative":
            return None
        lhs = name(d)
        args = [name(x) for x in a]
        at = op.attrs
        dt = d.type
        all_double = dt == DOUBLE and all(x.type == DOUBLE for x in a)
        if k == "const":
            return f"{lhs} = {at['value']!r}"
        if k == "param":
            return f"{lhs} = {at['param'].stored!r}"
        if k == "time":
            return f"{lhs} = {time}"
        if k == "input":
            return f"{lhs} = {_py_name(at['port'])}"
        if k == "state":
            return f"{lhs} = {state(at['state'])}"
        if k in ("not", "and", "or", "xor"):
            expr = {"not": f"1 - {args[0]}" if a else "", "and": f"{args[0]} & {args[1]}" if len(a) > 1 else "",
                    "or": f"{args[0]} | {args[1]}" if len(a) > 1 else "",
                    "xor": f"{args[0]} ^ {args[1]}" if len(a) > 1 else ""}[k]
            return f"{lhs} = {expr}"
        if k == "select":
            return f"{lhs} = {args[1]} if {args[0]} else {args[2]}"
        if k == "call":
            fn = self.bind(("math", at["func"]), lambda: MATH_FUNCTIONS[at["func"]])
            if dt != DOUBLE:
                conv = self.bind(("conv", DOUBLE, dt, "nearest", "saturate"),
                                 lambda: fixpt.converter(DOUBLE, dt, "nearest", "saturate"))
                return f"{lhs} = {conv}({fn}({', '.join(args)}))"
            return f"{lhs} = {fn}({', '.join(args)})"
        if k == "cmp":
            if all(x.type == DOUBLE for x in a):
                return f"{lhs} = 1 if {args[0]} {at['op']} {args[1]} else 0"
            fn = self.bind(("cmp", at["op"], a[0].type, a[1].type),
                           lambda: fixpt.comparator(at["op"], a[0].type, a[1].type))
            return f"{lhs} = {fn}({args[0]}, {args[1]})"
        if k == "lookup1d":
            fn = self.bind(("lut1", id(op)), lambda: fixpt.interpolator1d(
                a[0].type, at["bp"], at["bp_type"], at["table"], at["table_type"], dt, at["rnd"]))
            return f"{lhs} = {fn}({args[0]})"
        if k == "lookup2d":
            fn = self.bind(("lut2", id(op)), lambda: fixpt.interpolator2d(
                a[0].type, a[1].type, at["bpx"], at["bpx_type"], at["bpy"], at["bpy_type"],
                at["table"], at["table_type"], dt, at["rnd"]))
            return f"{lhs} = {fn}({args[0]}, {args[1]})"
        if all_double:
            x = args
            expr = {
                "convert": lambda: x[0],
                "add": lambda: f"{x[0]} + {x[1]}",
                "sub": lambda: f"{x[0]} - {x[1]}",
                "mul": lambda: f"{x[0]} * {x[1]}",
                "div": lambda: f"{x[0]} / {x[1]} if {x[1]} else _fdiv0({x[0]}, {x[1]})",
                "neg": lambda: f"-{x[0]}",
                "abs": lambda: f"abs({x[0]})",
                # NaN in either operand gives NaN (docs/fixed-point.md), without a call
                "min": lambda: f"{x[0]} if {x[0]} <= {x[1]} else ({x[1]} if ({x[1]} <= {x[0]} or {x[1]} != {x[1]}) else {x[0]})",
                "max": lambda: f"{x[0]} if {x[0]} >= {x[1]} else ({x[1]} if ({x[1]} >= {x[0]} or {x[1]} != {x[1]}) else {x[0]})",
                "shift": lambda: f"{x[0]} * {2.0 ** at['n']!r}",
            }[k]()
            return f"{lhs} = {expr}"
        r, o = at.get("rnd", "nearest"), at.get("ovf", "saturate")
        if k == "convert":
            fn = self.bind(("conv", a[0].type, dt, r, o), lambda: fixpt.converter(a[0].type, dt, r, o))
        elif k in ("add", "sub", "mul", "div", "min", "max"):
            factory = {"add": fixpt.adder, "sub": fixpt.subtracter, "mul": fixpt.multiplier,
                       "div": fixpt.divider, "min": fixpt.minimum, "max": fixpt.maximum}[k]
            fn = self.bind((k, a[0].type, a[1].type, dt, r, o), lambda: factory(a[0].type, a[1].type, dt, r, o))
        elif k in ("neg", "abs"):
            factory = fixpt.negator if k == "neg" else fixpt.absolute
            fn = self.bind((k, a[0].type, dt, r, o), lambda: factory(a[0].type, dt, r, o))
        elif k == "shift":
            fn = self.bind((k, a[0].type, at["n"], dt, r, o), lambda: fixpt.shifter(a[0].type, at["n"], dt, r, o))
        else:
            raise AssertionError(f"unhandled IR op {k}")
        return f"{lhs} = {fn}({', '.join(args)})"


def _py_name(s: str) -> str:
    out = "".join(c if c.isalnum() or c == "_" else "_" for c in s)
    return f"in_{out}"


def zero_of(t: DataType) -> Any:
    return 0.0 if t.is_float else 0


@dataclass
class CompiledSimulation:
    """A generated simulation function and what it needs."""

    program: Program
    source: str
    run: Callable[..., tuple]
    solver: str
    solver_step_ticks: int


def _split_program(p: Program) -> tuple[list[BlockCode], list[BlockCode], list[BlockCode]]:
    const = [c for c in p.blocks if c.rate == "constant"]
    cont = [c for c in p.blocks if c.rate == "continuous"]
    return const, cont, [c for c in p.blocks if c.rate not in ("constant",)]


def _hoistable(op: Op) -> bool:
    return op.kind in ("const", "param")


def compile_simulation(p: Program, solver: str = "rk4", solver_step: float | None = None,
                       method: str = "RK45", rtol: float = 1e-8, atol: float = 1e-10) -> CompiledSimulation:
    """Generate ``run(n_ticks) -> (logs, final_states)`` for a closed-loop program.

    ``solver`` is ``"rk4"`` (fixed step ``solver_step`` seconds, a multiple of the base tick) or
    ``"scipy"`` (``scipy.integrate.solve_ivp`` with ``method`` from one base tick to the next, so
    it stops at every sample hit)."""
    em = _Emitter()
    const_blocks, cont_blocks, timed = _split_program(p)
    cstates = p.continuous_states
    dstates = p.discrete_states
    cont_defined: set[int] = set()
    for c in cont_blocks:
        for op in c.output_ops:
            if op.dst is not None and not _hoistable(op):
                cont_defined.add(op.dst.id)
    for c in cont_blocks:
        for op in c.derivative_ops:
            if op.dst is not None and not _hoistable(op):
                cont_defined.add(op.dst.id)

    def vname(v: Var) -> str:
        return f"v{v.id}"

    def sname(s: State) -> str:
        return f"s{s.id}"

    prologue: list[str] = []
    body: list[str] = []

    # ---- hoisted constants and calibrations (loop invariant)
    for c in p.blocks:
        for op in c.output_ops + c.update_ops + c.derivative_ops:
            if _hoistable(op):
                prologue.append(em.op(op, vname, "0.0", sname))
    # ---- state initial values and held outputs
    for s in p.states:
        prologue.append(f"{sname(s)} = {s.init!r}")
    for c in timed:
        for op in c.output_ops:
            if op.dst is not None and not _hoistable(op):
                prologue.append(f"{vname(op.dst)} = {zero_of(op.dst.type)!r}")
    # ---- constant-rate blocks: once
    prologue.append("t = 0.0")
    for c in const_blocks:
        for op in c.output_ops:
            if not _hoistable(op):
                prologue.append(em.op(op, vname, "t", sname))

    num, den = p.base_tick.numerator, p.base_tick.denominator
    rate_ticks = [p.rate_ticks(r) for r in p.rates]
    for i, (per, off) in enumerate(rate_ticks):
        prologue.append(f"P{i}, O{i} = {per}, {off}")
    for i, sig in enumerate(p.signals):
        prologue.append(f"L{i} = [0] * (n_ticks + 1)")

    # ---- the loop: 1. outputs of due rate groups and continuous blocks, in sorted order
    body.append(f"t = k * {num} / {den}" if den != 1 or num != 1 else "t = float(k)")
    for i in range(len(rate_ticks)):
        body.append(f"h{i} = k >= O{i} and (k - O{i}) % P{i} == 0")
    current: Any = None
    indent = ""
    for c in timed:
        lines = [em.op(op, vname, "t", sname) for op in c.output_ops if not _hoistable(op)]
        lines = [l for l in lines if l]
        if not lines:
            continue
        if c.rate != current:
            current = c.rate
            if isinstance(c.rate, int):
                body.append(f"if h{c.rate}:")
                indent = "    "
            else:
                indent = ""
        body.extend(f"{indent}# {c.path}" if j == 0 else f"{indent}{l}" for j, l in
                    enumerate(["", *lines]))
    for i, sig in enumerate(p.signals):
        body.append(f"L{i}[k] = {vname(sig.var)}")
    body.append("if k == n_ticks:")
    body.append("    break")
    # ---- 2. discrete updates of the due rate groups (state writes take effect at the end)
    for ri in range(len(rate_ticks)):
        group = [c for c in timed if c.rate == ri and c.update_ops]
        if not group:
            continue
        body.append(f"if h{ri}:")
        commits: list[str] = []
        for c in group:
            body.append(f"    # {c.path} (update)")
            for op in c.update_ops:
                if op.kind == "update":
                    commits.append(f"    {sname(op.attrs['state'])} = {vname(op.args[0])}")
                elif not _hoistable(op):
                    body.append("    " + em.op(op, vname, "t", sname))
        body.extend(commits)
    # ---- 3. continuous integration over the tick, discrete outputs held
    step_ticks = 1
    if cstates:
        if solver == "rk4":
            step_ticks = _rk4(p, em, body, cont_blocks, cstates, cont_defined, vname, sname, solver_step)
        elif solver == "scipy":
            _scipy(p, em, body, prologue, cont_blocks, cstates, cont_defined, vname, sname, method, rtol, atol)
        else:
            from mbd.errors import SimulationError
            raise SimulationError(f"unknown solver {solver!r}; expected 'rk4' or 'scipy'")

    src = ["def run(n_ticks):"]
    src += ["    " + l for l in prologue]
    src.append("    for k in range(n_ticks + 1):")
    src += ["        " + l for l in body]
    logs = ", ".join(f"L{i}" for i in range(len(p.signals)))
    finals = ", ".join(f"{sname(s)}" for s in p.states)
    src.append(f"    return ({logs}{',' if p.signals else ''}), ({finals}{',' if p.states else ''})")
    source = "\n".join(src) + "\n"
    ns = dict(em.bindings)
    exec(compile(source, f"<mbd:{p.name}>", "exec"), ns)
    return CompiledSimulation(p, source, ns["run"], solver, step_ticks)


def _stage_ops(cont_blocks: list[BlockCode], include_outputs: bool) -> list[Op]:
    ops: list[Op] = []
    for c in cont_blocks:
        if include_outputs:
            ops.extend(op for op in c.output_ops if not _hoistable(op))
    for c in cont_blocks:
        ops.extend(op for op in c.derivative_ops if not _hoistable(op))
    return ops


def _rk4(p, em, body, cont_blocks, cstates, cont_defined, vname, sname, solver_step) -> int:
    from mbd.block import seconds_to_fraction
    from mbd.errors import SimulationError
    h_frac = seconds_to_fraction(solver_step) if solver_step else p.base_tick
    ratio = h_frac / p.base_tick
    if ratio != 1:
        raise SimulationError(f"the RK4 step {float(h_frac)} s must equal the base tick "
                              f"{float(p.base_tick)} s (every discrete period is a multiple of it)")
    h = float(h_frac)
    deriv_of = {op.attrs["state"].id: op.args[0] for c in cont_blocks for op in c.derivative_ops
                if op.kind == "derivative"}
    missing = [s for s in cstates if s.id not in deriv_of]
    if missing:
        raise SimulationError(f"{missing[0].origin}: continuous state {missing[0].name!r} has no derivative")
    body.append("# continuous integration: classical RK4 over one tick")
    for stage in (1, 2, 3, 4):
        suffix = "" if stage == 1 else f"_{stage}"

        def vn(v: Var, suffix=suffix) -> str:
            return f"v{v.id}{suffix}" if v.id in cont_defined else f"v{v.id}"

        def sn(s: State, stage=stage) -> str:
            return sname(s) if stage == 1 else f"x{s.id}_{stage}"

        tname = {1: "t", 2: "t_h", 3: "t_h", 4: "t_1"}[stage]
        if stage == 2:
            body.append(f"t_h = t + {h / 2!r}")
            body.append(f"t_1 = t + {h!r}")
        for op in _stage_ops(cont_blocks, include_outputs=stage > 1):
            line = em.op(op, vn, tname, sn)
            if line:
                body.append(line)
        for s in cstates:
            body.append(f"d{s.id}_{stage} = {vn(deriv_of[s.id])}")
        if stage < 4:
            c = h / 2 if stage < 3 else h
            for s in cstates:
                body.append(f"x{s.id}_{stage + 1} = {sname(s)} + {c!r} * d{s.id}_{stage}")
    for s in cstates:
        body.append(f"{sname(s)} = {sname(s)} + {h / 6!r} * (d{s.id}_1 + 2.0 * (d{s.id}_2 + d{s.id}_3) + d{s.id}_4)")
    return 1


def _scipy(p, em, body, prologue, cont_blocks, cstates, cont_defined, vname, sname, method, rtol, atol) -> None:
    from scipy.integrate import solve_ivp
    deriv_of = {op.attrs["state"].id: op.args[0] for c in cont_blocks for op in c.derivative_ops
                if op.kind == "derivative"}
    ops = _stage_ops(cont_blocks, include_outputs=True)
    held = sorted({a.id for op in ops for a in op.args if a.id not in cont_defined})
    held_vars = {a.id: a for op in ops for a in op.args}
    fn = ["def _deriv(t, y, H):"]
    for i, s in enumerate(cstates):
        fn.append(f"    y{s.id} = y[{i}]")
    for j, vid in enumerate(held):
        fn.append(f"    v{vid} = H[{j}]")
    for op in ops:
        line = em.op(op, vname, "t", lambda s: f"y{s.id}")
        if line:
            fn.append("    " + line)
    fn.append(f"    return [{', '.join(vname(deriv_of[s.id]) for s in cstates)}]")
    ns = dict(em.bindings)
    exec(compile("\n".join(fn) + "\n", f"<mbd:{p.name}:deriv>", "exec"), ns)
    deriv = ns["_deriv"]

    def integrate(t0: float, t1: float, y0: list[float], held_values: tuple) -> list[float]:
        sol = solve_ivp(deriv, (t0, t1), y0, method=method, rtol=rtol, atol=atol, args=(held_values,))
        if not sol.success:
            from mbd.errors import SimulationError
            raise SimulationError(f"solve_ivp failed at t={t0}: {sol.message}")
        return [float(v) for v in sol.y[:, -1]]

    em.bindings["_integrate"] = integrate
    num, den = p.base_tick.numerator, p.base_tick.denominator
    ys = ", ".join(sname(s) for s in cstates)
    hs = ", ".join(f"v{vid}" for vid in held)
    body.append("# continuous integration: scipy solve_ivp from this tick to the next")
    body.append(f"{ys}{',' if len(cstates) == 1 else ''} = _integrate(t, (k + 1) * {num} / {den}, [{ys}], ({hs}{',' if len(held) == 1 else ''}))")
