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
from mbd.compiler import BlockCode, BlockRole, Program, Rate
from mbd.ir import OP_KINDS, Op, State, Var, reads_major_time
from mbd.types import DOUBLE, DataType

_INF = float("inf")


#: ops whose value may be folded into the single expression that uses it
_INLINABLE = frozenset(OP_KINDS) - {"state", "time", "input", "const", "param", "update", "derivative"}


class _Emitter:
    """Prints ops as Python expressions; collects the closures they need (bound once)."""

    def __init__(self) -> None:
        self.bindings: dict[str, Any] = {"_fdiv0": fixpt.ieee_div, "_INF": _INF, "_NAN": math.nan}
        self._fn_names: dict[tuple, str] = {}

    def bind(self, key: tuple, factory: Callable[[], Any]) -> str:
        name = self._fn_names.get(key)
        if name is None:
            name = f"_f{len(self._fn_names)}"
            self._fn_names[key] = name
            self.bindings[name] = factory()
        return name

    def expr(self, op: Op, args: list[str], time: str, state: Callable[[State], str]) -> str:
        """The Python expression computing ``op.dst`` from operand expressions ``args``."""
        k, d, a, at = op.kind, op.dst, op.args, op.attrs
        dt = d.type
        if k == "const":
            return literal(at["value"])
        if k == "param":
            return literal(at["param"].stored)
        if k == "time":
            return time
        if k == "input":
            return _py_name(at["port"])
        if k == "state":
            return state(at["state"])
        if k == "not":
            return f"1 - {args[0]}"
        if k in ("and", "or", "xor"):
            return f"{args[0]} {dict(zip(('and', 'or', 'xor'), '&|^'))[k]} {args[1]}"
        if k == "select":
            return f"{args[1]} if {args[0]} else {args[2]}"
        if k == "call":
            fn = self.bind(("math", at["func"]), lambda: fixpt.MATH_FUNCTIONS[at["func"]])
            if dt != DOUBLE:
                conv = self.bind(("conv", DOUBLE, dt, "nearest", "saturate"),
                                 lambda: fixpt.converter(DOUBLE, dt, "nearest", "saturate"))
                return f"{conv}({fn}({', '.join(args)}))"
            return f"{fn}({', '.join(args)})"
        if k == "cmp":
            if all(x.type == DOUBLE for x in a):
                return f"1 if {args[0]} {at['op']} {args[1]} else 0"
            fn = self.bind(("cmp", at["op"], a[0].type, a[1].type),
                           lambda: fixpt.comparator(at["op"], a[0].type, a[1].type))
            return f"{fn}({args[0]}, {args[1]})"
        if k == "lookup1d":
            fn = self.bind(("lut1", id(op)), lambda: fixpt.interpolator1d(
                a[0].type, at["bp"], at["bp_type"], at["table"], at["table_type"], dt, at["rnd"]))
            return f"{fn}({args[0]})"
        if k == "lookup2d":
            fn = self.bind(("lut2", id(op)), lambda: fixpt.interpolator2d(
                a[0].type, a[1].type, at["bpx"], at["bpx_type"], at["bpy"], at["bpy_type"],
                at["table"], at["table_type"], dt, at["rnd"]))
            return f"{fn}({args[0]}, {args[1]})"
        if dt == DOUBLE and all(x.type == DOUBLE for x in a):
            x = args
            if k == "convert":
                return x[0]
            if k in ("add", "sub", "mul"):
                return f"{x[0]} {dict(add='+', sub='-', mul='*')[k]} {x[1]}"
            if k == "div":
                return f"{x[0]} / {x[1]} if {x[1]} else _fdiv0({x[0]}, {x[1]})"
            if k == "neg":
                return f"-{x[0]}"
            if k == "abs":
                return f"abs({x[0]})"
            if k in ("min", "max"):
                # NaN in either operand gives NaN (docs/fixed-point.md), without a call
                c = "<=" if k == "min" else ">="
                return f"{x[0]} if {x[0]} {c} {x[1]} else ({x[1]} if ({x[1]} {c} {x[0]} or {x[1]} != {x[1]}) else {x[0]})"
            if k == "shift":
                fn = self.bind(("ldexp",), lambda: fixpt.c_ldexp)
                return f"{fn}({x[0]}, {int(at['n'])})"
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
        return f"{fn}({', '.join(args)})"


def _comment(text: str) -> str:
    """A comment line from user text (block paths): printable ASCII only, so a name can neither
    end the comment nor look like a statement."""
    return "# " + "".join(c if " " <= c <= "~" else "?" for c in text).replace("{", "{{").replace("}", "}}")


def _fill_empty_blocks(lines: list[str]) -> list[str]:
    """Add ``pass`` to an ``if`` whose statements were all folded away or dead."""
    out: list[str] = []
    for i, line in enumerate(lines):
        out.append(line)
        if line.rstrip().endswith(":") and not line.lstrip().startswith("#"):
            indent = len(line) - len(line.lstrip())
            body = next((l for l in lines[i + 1:] if not l.lstrip().startswith("#")), None)
            if body is None or len(body) - len(body.lstrip()) <= indent:
                out.append(" " * (indent + 4) + "pass")
    return out


@dataclass
class _Line:
    """One statement of the generated body: an op (``name = expr``) or a template whose ``{}``
    slots are filled with the names in ``uses``."""

    indent: int
    segment: int
    op: Op | None = None
    name: str = ""
    operands: list[str] = field(default_factory=list)
    time: str = "t"
    state: Callable[[State], str] | None = None
    template: str = ""


class _Body:
    """Collects lines, then prints them, folding every single-use pure value into its user.

    Folding is what makes the generated Python as fast as a hand-written loop: a value used once,
    in the same straight-line segment (no ``if`` boundary between), is not stored in a local but
    written inline. State reads, time and inputs are never folded, so a deferred state write can
    never be seen by an expression that should have read the old value.
    """

    def __init__(self, em: _Emitter) -> None:
        self.em = em
        self.lines: list[_Line] = []
        self.segment = 0
        self.indent = 0

    def new_segment(self, indent: int) -> None:
        self.segment += 1
        self.indent = indent

    def op(self, op: Op, name: Callable[[Var], str], time: str, state: Callable[[State], str]) -> None:
        if op.kind in ("update", "derivative"):
            return
        self.lines.append(_Line(self.indent, self.segment, op, name(op.dst), [name(a) for a in op.args],
                                time, state))

    def raw(self, template: str, *uses: str) -> None:
        self.lines.append(_Line(self.indent, self.segment, None, "", list(uses), template=template))

    def render(self, base_indent: str, keep_all: bool = False, keep: frozenset[str] = frozenset()) -> list[str]:
        """Print the lines; ``keep_all`` stores every value (for a prologue whose values the
        loop body reads), ``keep`` the named ones (values another function reads)."""
        uses: dict[str, list[int]] = {}
        for ln in self.lines:
            for u in ln.operands:
                uses.setdefault(u, []).append(ln.segment)
        pending: dict[str, tuple[str, str]] = {}   # name -> (expression, its form as a condition)
        alias: dict[str, str] = {}                 # name -> a variable that holds the same value
        out: list[str] = []
        for ln in self.lines:
            pad = base_indent + "    " * ln.indent
            op = ln.op
            if op is not None and not keep_all and (op.kind == "time" or (
                    op.kind == "state" and op.attrs["state"].kind == "continuous")):
                # time and continuous states do not change before the tick's last line: use them
                # by name instead of copying them into a local
                alias[ln.name] = self.em.expr(op, [], ln.time, ln.state)
                continue
            if op is not None:
                # an operand the expression names twice is stored, not folded (never computed twice)
                probe = self.em.expr(op, [f"\x00{i}\x00" for i in range(len(ln.operands))], ln.time, ln.state)
                for i, u in enumerate(ln.operands):
                    if u in pending and probe.count(f"\x00{i}\x00") > 1:
                        out.append(f"{pad}{u} = {pending.pop(u)[0]}")
            args = []
            for i, u in enumerate(ln.operands):
                if u in alias:
                    args.append(alias[u])
                elif u in pending:
                    expr, cond = pending.pop(u)
                    args.append(f"({cond if op is not None and op.kind == 'select' and i == 0 else expr})")
                else:
                    args.append(u)
            if op is None:
                out.append(pad + ln.template.format(*args))
                continue
            expr = self.em.expr(op, args, ln.time, ln.state)
            used = uses.get(ln.name, [])
            if (not keep_all and ln.name not in keep and op.kind in _INLINABLE and len(used) == 1
                    and used[0] == ln.segment and len(expr) < 400):
                cond = expr
                if op.kind == "cmp" and expr.startswith("1 if ") and expr.endswith(" else 0"):
                    cond = expr[5:-7]
                pending[ln.name] = (expr, cond)
            elif used or keep_all or ln.name in keep:
                out.append(f"{pad}{ln.name} = {expr}")
            # else: dead value (e.g. an unused stage output), not emitted
        return _fill_empty_blocks(out)


def _py_name(s: str) -> str:
    out = "".join(c if c.isalnum() or c == "_" else "_" for c in s)
    return f"in_{out}"


def literal(v: Any) -> str:
    """A Python literal for a stored value; non-finite floats refer to bound names."""
    if isinstance(v, float) and not math.isfinite(v):
        return "_NAN" if v != v else ("_INF" if v > 0 else "-_INF")
    return repr(v)


def zero_of(t: DataType) -> Any:
    return 0.0 if t.is_float else 0


@dataclass
class CompiledSimulation:
    """A generated simulation function and what it needs."""

    program: Program
    source: str
    run: Callable[..., tuple]
    solver: str


def split_program(p: Program) -> tuple[list[BlockCode], list[BlockCode], list[BlockCode]]:
    const = [c for c in p.blocks if c.rate.is_constant]
    cont = [c for c in p.blocks if c.rate.is_continuous]
    return const, cont, [c for c in p.blocks if not c.rate.is_constant]


def _hoistable(op: Op, pinned: frozenset[int] = frozenset()) -> bool:
    """Constants and calibrations are computed once, before the loop, except the ``pinned`` ones:
    the outputs of blocks whose rate has an offset, which must read 0 before their first hit."""
    return op.kind in ("const", "param") and op.dst.id not in pinned


@dataclass
class ExternalComponent:
    """A component implemented outside the generated Python (its compiled C, in SIL).

    ``calls`` lists, fastest rate first, ``(rate, function)``: at each hit of program rate
    ``rate`` the harness calls ``function(*inports)`` with the stored values of the component's
    inports (``ComponentIO`` order) and it returns the stored values of the outports that rate
    computes, in ``outputs[rate]`` order (outport names)."""

    calls: list[tuple[int, Callable[..., tuple]]]
    outputs: dict[int, list[str]]


def compile_simulation(p: Program, solver: str = "rk4", solver_step: float | None = None,
                       method: str = "RK45", rtol: float = 1e-8, atol: float = 1e-10,
                       externals: dict[str, ExternalComponent] | None = None) -> CompiledSimulation:
    """Generate ``run(n_ticks) -> (logs, final_states)`` for a closed-loop program.

    ``solver`` is ``"rk4"`` (fixed step ``solver_step`` seconds, equal to the base tick) or
    ``"scipy"`` (``scipy.integrate.solve_ivp`` with ``method`` from one base tick to the next, so
    it stops at every sample hit). ``externals`` replaces components (by path) with outside
    implementations: their blocks are not generated; their inports' conversions still are, and
    one call per due rate takes their place, after every input is computed (components run as a
    unit, ``docs/simulation.md``)."""
    from mbd.errors import SimulationError

    if solver not in ("rk4", "scipy"):
        raise SimulationError(f"unknown solver {solver!r}; expected 'rk4' or 'scipy'")
    externals = externals or {}

    def replaced_blocks(prog: Program) -> set[int]:
        return {id(c) for c in prog.blocks if c.component in externals
                and c.role is not BlockRole.BOUNDARY_INPORT}

    replaced = replaced_blocks(p)
    for path in externals:
        if path not in p.component_io:
            raise SimulationError(f"no component {path!r} to replace; components: {', '.join(p.component_io)}")
    inside = {op.dst.id for c in p.blocks if id(c) in replaced for op in c.output_ops if op.dst is not None}
    outport_vars = {v.id for path in externals for _, v in p.component_io[path].outports}
    for sig in p.signals:
        if sig.var.id in inside and sig.var.id not in outport_vars:
            raise SimulationError(f"signal {sig.name!r} ({sig.source}) is inside a component implemented "
                                  "outside the simulator; log its outports instead")
    em = _Emitter()
    rate_ticks = [p.rate_ticks(r) for r in p.rates]
    # the outputs of blocks at a rate with an offset read 0 until the first hit: never constants
    pinned = frozenset(v.id for c in p.blocks if c.rate.is_discrete and rate_ticks[c.rate.index][1] > 0
                       for v in c.outputs.values())
    p = _fold_constants(p, em, pinned)
    replaced = replaced_blocks(p)  # folding made new BlockCodes
    const_blocks, cont_blocks, timed = split_program(p)
    cstates = p.continuous_states
    # values computed in the continuous section get a fresh name in every RK4 stage, except the
    # major-step time (discontinuous sources): it is the tick's ``t`` in every stage
    cont_defined = {op.dst.id for c in cont_blocks for op in c.output_ops + c.derivative_ops
                    if op.dst is not None and not _hoistable(op) and not reads_major_time(op)}

    def vname(v: Var) -> str:
        return f"v{v.id}"

    def sname(s: State) -> str:
        return f"s{s.id}"

    def hoisted(op: Op) -> bool:
        return _hoistable(op, pinned)

    pro = _Body(em)
    # ---- hoisted constants and calibrations (loop invariant), states, held outputs
    for c in p.blocks:
        for op in c.output_ops + c.update_ops + c.derivative_ops:
            if hoisted(op):
                pro.op(op, vname, "0.0", sname)
    for st in p.states:
        pro.raw(f"{sname(st)} = {literal(st.init)}")
    for c in timed:
        for op in c.output_ops:
            if op.dst is not None and not hoisted(op):
                pro.raw(f"{vname(op.dst)} = {zero_of(op.dst.type)!r}")
    # ---- constant-rate blocks: once, before the loop
    pro.raw("t = 0.0")
    for c in const_blocks:
        for op in c.output_ops:
            if not _hoistable(op):
                pro.op(op, vname, "t", sname)
    num, den = p.base_tick.numerator, p.base_tick.denominator
    for i, sig in enumerate(p.signals):
        pro.raw(f"L{i} = [0] * (n_ticks + 1)")

    body = _Body(em)
    # ---- 1. outputs of the due rate groups and of the continuous blocks, in sorted order
    body.raw(f"t = k * {num} / {den}")
    for i, (per, off) in enumerate(rate_ticks):
        body.raw(f"h{i} = k % {per} == 0" if off == 0 else f"h{i} = k >= {off} and (k - {off}) % {per} == 0")
    last_of: dict[str, int] = {}
    for j, c in enumerate(timed):
        if id(c) in replaced:
            last_of[c.component] = j
    current: Any = None
    for j, c in enumerate(timed):
        ops = [op for op in c.output_ops if not hoisted(op)] if id(c) not in replaced else []
        if id(c) in replaced and last_of.get(c.component) == j:
            _external_calls(body, c.component, externals, p, list(externals).index(c.component), em)
            current = None
            continue
        if not ops:
            continue
        if c.rate != current:
            current = c.rate
            body.new_segment(0)
            if c.rate.is_discrete:
                body.raw(f"if h{c.rate.index}:")
                body.new_segment(1)
        body.raw(_comment(c.path))
        for op in ops:
            body.op(op, vname, "t", sname)
    body.new_segment(0)
    for i, sig in enumerate(p.signals):
        body.raw(f"L{i}[k] = {{}}", vname(sig.var))
    body.raw("if k == n_ticks:")
    body.raw("    break")
    # ---- 2. discrete updates of the due rate groups (state writes take effect at the end)
    for ri in range(len(rate_ticks)):
        group = [c for c in timed if c.rate == Rate.discrete(ri) and c.update_ops and id(c) not in replaced]
        if not group:
            continue
        body.new_segment(0)
        body.raw(f"if h{ri}:")
        body.new_segment(1)
        commits: list[tuple[str, str]] = []
        for c in group:
            body.raw(_comment(f"{c.path} (update)"))
            for op in c.update_ops:
                if op.kind == "update":
                    commits.append((sname(op.attrs["state"]), vname(op.args[0])))
                elif not hoisted(op):
                    body.op(op, vname, "t", sname)
        for target, value in commits:
            body.raw(f"{target} = {{}}", value)
    # ---- 3. continuous integration over the tick, discrete outputs held
    body.new_segment(0)
    if cstates:
        if solver == "rk4":
            _rk4(p, body, cont_blocks, cstates, cont_defined, vname, sname, solver_step)
        else:
            _scipy(p, em, body, cont_blocks, cstates, cont_defined, vname, sname, method, rtol, atol)

    src = ["def run(n_ticks):"]
    src += pro.render("    ", keep_all=True)
    src.append("    for k in range(n_ticks + 1):")
    src += body.render("        ")
    logs = ", ".join(f"L{i}" for i in range(len(p.signals)))
    finals = ", ".join(f"{sname(s)}" for s in p.states)
    src.append(f"    return ({logs}{',' if p.signals else ''}), ({finals}{',' if p.states else ''})")
    source = "\n".join(src) + "\n"
    ns = dict(em.bindings)
    exec(compile(source, f"<mbd:{p.name}>", "exec"), ns)
    return CompiledSimulation(p, source, ns["run"], solver)


def _external_calls(body: "_Body", path: str, externals: dict[str, ExternalComponent], p: Program,
                    index: int, em: "_Emitter") -> None:
    """One call per rate of an external component, at its place in the sorted order."""
    ext = externals[path]
    io = p.component_io[path]
    out_var = dict(io.outports)
    ins = [f"v{v.id}" for _, v in io.inports]
    for ri, fn in ext.calls:
        name = f"_x{index}_{ri}"
        em.bindings[name] = fn
        outs = [f"v{out_var[n].id}" for n in ext.outputs[ri]]
        body.new_segment(0)
        body.raw(f"if h{ri}:")
        body.new_segment(1)
        body.raw(_comment(f"{path} (external)"))
        lhs = ", ".join(outs) + ("," if len(outs) == 1 else "") if outs else "_"
        body.raw(f"{lhs} = {name}(" + ", ".join("{}" for _ in ins) + ")", *ins)
    body.new_segment(0)


def _fold_constants(p: Program, em: _Emitter, pinned: frozenset[int] = frozenset()) -> Program:
    """A copy of ``p`` in which every pure op whose operands are all constants is a constant.

    The value is computed by the very expression the op would run as (the same ``mbd.fixpt``
    closure or IEEE operation), once, at compile time; e.g. a plant input that is a constant
    grade costs no ``sin`` per RK4 stage. A ``pinned`` var (the output of a block at an offset
    rate) becomes a constant op itself, but is not a known value to its readers: it is 0 until its
    block's first hit."""
    import dataclasses

    known: dict[int, Any] = {}

    def fold(ops: list[Op]) -> list[Op]:
        out = []
        for op in ops:
            if op.kind in ("const", "param"):
                if op.dst.id not in pinned:
                    known[op.dst.id] = op.attrs["value"] if op.kind == "const" else op.attrs["param"].stored
            elif op.kind in _INLINABLE and op.args and all(a.id in known for a in op.args):
                expr = em.expr(op, [literal(known[a.id]) for a in op.args], "t", lambda st: "")
                value = eval(expr, dict(em.bindings))  # noqa: S307 - our own generated expression
                if op.dst.id not in pinned:
                    known[op.dst.id] = value
                op = Op("const", op.dst, (), {"value": value}, op.origin)
            out.append(op)
        return out

    # every block's outputs first: update and derivative code may read any block's outputs
    outputs = [fold(c.output_ops) for c in p.blocks]
    blocks = [dataclasses.replace(c, output_ops=outs, update_ops=fold(c.update_ops),
                                  derivative_ops=fold(c.derivative_ops)) for c, outs in zip(p.blocks, outputs)]
    return dataclasses.replace(p, blocks=blocks)


def derivative_values(cont_blocks: list[BlockCode], cstates: list[State]) -> dict[int, Var]:
    from mbd.errors import SimulationError
    deriv_of = {op.attrs["state"].id: op.args[0] for c in cont_blocks for op in c.derivative_ops
                if op.kind == "derivative"}
    missing = [s for s in cstates if s.id not in deriv_of]
    if missing:
        raise SimulationError(f"{missing[0].origin}: continuous state {missing[0].name!r} has no derivative")
    return deriv_of


def derivative_slice(cont_blocks: list[BlockCode], deriv_of: dict[int, Var]) -> list[Op]:
    """The continuous ops (outputs, then derivatives) that the derivatives depend on, in order:
    a stage re-evaluates only what feeds a derivative."""
    ops = [op for c in cont_blocks for op in c.output_ops if not _hoistable(op)]
    ops += [op for c in cont_blocks for op in c.derivative_ops if not _hoistable(op) and op.dst is not None]
    needed = {v.id for v in deriv_of.values()}
    kept: list[Op] = []
    for op in reversed(ops):
        if op.dst.id in needed:
            kept.append(op)
            needed.update(a.id for a in op.args)
    kept.reverse()
    return kept


def _rk4(p, body: _Body, cont_blocks, cstates, cont_defined, vname, sname, solver_step) -> None:
    from mbd.block import seconds_to_fraction
    from mbd.errors import SimulationError
    h_frac = seconds_to_fraction(solver_step) if solver_step else p.base_tick
    if h_frac != p.base_tick:
        raise SimulationError(f"the RK4 step {float(h_frac)} s must equal the base tick "
                              f"{float(p.base_tick)} s (every discrete period is a multiple of it)")
    h = float(h_frac)
    deriv_of = derivative_values(cont_blocks, cstates)
    stage_ops = derivative_slice(cont_blocks, deriv_of)
    derivative_only = [op for c in cont_blocks for op in c.derivative_ops
                       if not _hoistable(op) and op.dst is not None]
    num, den = p.base_tick.numerator, p.base_tick.denominator
    body.raw("# continuous integration: classical RK4 over one tick")
    for stage in (1, 2, 3, 4):
        suffix = "" if stage == 1 else f"_{stage}"

        def vn(v: Var, suffix=suffix) -> str:
            return f"v{v.id}{suffix}" if v.id in cont_defined else f"v{v.id}"

        def sn(s: State, stage=stage) -> str:
            return sname(s) if stage == 1 else f"x{s.id}_{stage}"

        tname = {1: "t", 2: "t_h", 3: "t_h", 4: "t_1"}[stage]
        if stage == 2:  # stage times from the tick count, exactly as t itself
            body.raw(f"t_h = (2 * k + 1) * {num} / {2 * den}")
            body.raw(f"t_1 = (k + 1) * {num} / {den}")
        # stage 1 reuses the tick's outputs; later stages re-evaluate what the derivatives need
        ops = [op for op in stage_ops if op in derivative_only] if stage == 1 else stage_ops
        for op in ops:
            # a discontinuous source reads the major-step time t in every stage (it holds over
            # the step: docs/simulation.md)
            body.op(op, vn, "t" if reads_major_time(op) else tname, sn)
        for s in cstates:
            body.raw(f"d{s.id}_{stage} = {{}}", vn(deriv_of[s.id]))
        if stage < 4:
            c = h / 2 if stage < 3 else h
            for s in cstates:
                body.raw(f"x{s.id}_{stage + 1} = {sname(s)} + {c!r} * d{s.id}_{stage}")
    for s in cstates:
        body.raw(f"{sname(s)} = {sname(s)} + {h / 6!r} * (d{s.id}_1 + 2.0 * (d{s.id}_2 + d{s.id}_3) + d{s.id}_4)")


def _scipy(p, em: _Emitter, body: _Body, cont_blocks, cstates, cont_defined, vname, sname, method, rtol, atol) -> None:
    from scipy.integrate import solve_ivp
    from mbd.errors import SimulationError
    deriv_of = derivative_values(cont_blocks, cstates)
    # the major-step time is not re-evaluated between ticks: it is held (the tick's t), like a
    # discrete output (it is not in cont_defined)
    ops = [op for op in derivative_slice(cont_blocks, deriv_of) if not reads_major_time(op)]
    operands = [a for op in ops for a in op.args] + list(deriv_of.values())
    held = sorted({a.id for a in operands if a.id not in cont_defined})
    fn = _Body(em)
    for i, s in enumerate(cstates):
        fn.raw(f"y{s.id} = y[{i}]")
    for j, vid in enumerate(held):
        fn.raw(f"v{vid} = H[{j}]")
    for op in ops:
        fn.op(op, vname, "t", lambda s: f"y{s.id}")
    fn.raw("return [" + ", ".join("{}" for _ in cstates) + "]", *(vname(deriv_of[s.id]) for s in cstates))
    source = "def _deriv(t, y, H):\n" + "\n".join(fn.render("    ")) + "\n"
    ns = dict(em.bindings)
    exec(compile(source, f"<mbd:{p.name}:deriv>", "exec"), ns)
    deriv = ns["_deriv"]

    def integrate(t0: float, t1: float, y0: list[float], held_values: tuple) -> list[float]:
        sol = solve_ivp(deriv, (t0, t1), y0, method=method, rtol=rtol, atol=atol, args=(held_values,))
        if not sol.success:
            raise SimulationError(f"solve_ivp failed at t={t0}: {sol.message}")
        return [float(v) for v in sol.y[:, -1]]

    em.bindings["_integrate"] = integrate
    num, den = p.base_tick.numerator, p.base_tick.denominator
    ys = ", ".join(sname(s) for s in cstates)
    slots = ", ".join("{}" for _ in held)
    body.raw("# continuous integration: scipy solve_ivp from this tick to the next")
    body.raw(f"{ys}{',' if len(cstates) == 1 else ''} = _integrate(t, (k + 1) * {num} / {den}, [{ys}], "
             f"({slots}{',' if len(held) == 1 else ''}))", *(f"v{vid}" for vid in held))


@dataclass
class ComponentStep:
    """A component compiled on its own, stepped from outside (as its C code is).

    ``state`` holds the discrete states in ``program.states`` order, then the values held between
    the component's rates; ``step(i, inputs)`` runs rate ``i``'s outputs and updates once and
    returns the outputs computed at that rate, by outport name."""

    program: Program
    source: str
    init: Callable[[], list]
    steps: list[Callable[..., tuple]]
    outputs_of_rate: list[list[str]]

    def step(self, rate: int, state: list, inputs: dict[str, Any]) -> dict[str, Any]:
        names = self.outputs_of_rate[rate]
        values = self.steps[rate](state, **{_py_name(k): v for k, v in inputs.items()})
        return dict(zip(names, values))


def compile_component_step(p: Program) -> ComponentStep:
    """Python step functions of a component's program (``component_interface(c).program``)."""
    from mbd.errors import SimulationError

    em = _Emitter()
    slot = {st.id: i for i, st in enumerate(p.states)}
    rate_of: dict[int, Rate] = {}
    for c in p.blocks:
        for op in c.output_ops + c.update_ops:
            # inputs and calibrations read the same at every rate of a step; every other value
            # another rate reads is held (a state read included: a faster update may have run)
            if op.dst is not None and op.kind not in ("input", "param"):
                rate_of[op.dst.id] = c.rate
    held: dict[int, int] = {}
    for c in p.blocks:
        for op in c.output_ops + c.update_ops:
            for a in op.args:
                if a.id in rate_of and rate_of[a.id] != c.rate and a.id not in held:
                    held[a.id] = len(slot) + len(held)
    def vname(v: Var) -> str:
        return f"S[{held[v.id]}]" if v.id in held else f"v{v.id}"

    def sname(st: State) -> str:
        return f"S[{slot[st.id]}]"

    inputs = ", ".join(_py_name(n) for n, _, _ in p.inputs)
    src: list[str] = []
    outs_of_rate: list[list[str]] = []
    for ri in range(len(p.rates)):
        body = _Body(em)
        blocks = [c for c in p.blocks if c.rate == Rate.discrete(ri)]
        # inputs and calibrations are read the same at every rate: each rate's function reads
        # the ones it uses itself (the unused ones are dead and not printed)
        for c in p.blocks:
            if c.rate != Rate.discrete(ri):
                for op in c.output_ops + c.update_ops:
                    if op.kind in ("input", "param"):
                        body.op(op, vname, "0.0", sname)
        for c in blocks:
            for op in c.output_ops:
                if op.kind == "time":
                    raise SimulationError(f"{op.origin}: a component stepped on its own has no time")
                body.op(op, vname, "0.0", sname)
        commits = []
        for c in blocks:
            for op in c.update_ops:
                if op.kind == "update":
                    commits.append((sname(op.attrs["state"]), vname(op.args[0])))
                else:
                    body.op(op, vname, "0.0", sname)
        for target, value in commits:
            body.raw(f"{target} = {{}}", value)
        outs = [(n, v) for n, v, _ in p.outputs if rate_of.get(v.id, Rate.discrete(ri)) == Rate.discrete(ri)]
        outs_of_rate.append([n for n, _ in outs])
        body.raw("return (" + "".join("{}, " for _ in outs) + ")", *(vname(v) for _, v in outs))
        keep = frozenset(vname(Var(i, DOUBLE)) for i in held)
        src.append(f"def step_{ri}(S{', ' if inputs else ''}{inputs}):")
        src += body.render("    ", keep=keep)
    inits = [literal(st.init) for st in p.states] + ["0"] * len(held)
    src.append(f"def init():\n    return [{', '.join(inits)}]")
    source = "\n".join(src) + "\n"
    ns = dict(em.bindings)
    exec(compile(source, f"<mbd:{p.name}:step>", "exec"), ns)
    return ComponentStep(p, source, ns["init"], [ns[f"step_{i}"] for i in range(len(p.rates))], outs_of_rate)
