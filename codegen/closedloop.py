"""A whole closed loop (plants, components, scenario sources) as one C function, for fast runs.

The double-precision backend: the same printer as the components (``codegen.cprint``) prints every
op, including the continuous plants, and the tick procedure of ``docs/simulation.md`` is printed
around them from the tick plan (``mbd.schedule``) that the Python backend prints too: outputs of
the due blocks in sorted order, logging, the discrete updates committed together, then one RK4
step whose stages, stage times and association are the Python backend's. With ``-ffp-contract=off`` (no fused
multiply-add) and the same libm, the C run is bit-identical to MIL, which is what lets a SIL run
compare a fixed-point controller bit for bit even though its inputs come from a double plant.

The generated unit defines::

    int64_t <name>_run(int64_t n_ticks, double *log, double *final_states);
    int64_t <name>_run_split(int64_t n_ticks, double *log, int64_t *stored, double *final_states);

``log`` holds ``n_signals * (n_ticks + 1)`` doubles, signal-major (a fixed-point signal is logged as
its stored integer, exactly); ``final_states`` receives the states at ``t_end`` (stored values).
Both return the number of ticks run. ``<name>_run_split`` is the same run logged the way a result
holds it (``mbd.simulate.SimResult``), so that nothing needs converting afterwards: in ``log``, a
fixed-point or integer signal's *real* value, ``(double)q * 2^-frac`` (exact, the value
``result_from_logs`` computes from the stored value), and in ``stored``, its stored integer ``q``,
at ``stored[j * (n_ticks + 1) + k]`` for the ``j``-th such signal in logging order
(:func:`integer_signals`). ``stored`` NULL is ``<name>_run``'s log.
"""
from __future__ import annotations

from fractions import Fraction

from codegen.ccode import ComponentCode
from codegen.cprint import _Printer, ctype, literal
from codegen.names import c_comment, c_identifier
from mbd.compiler import Program, Rate
from mbd.errors import CodegenError
from mbd.ir import C_CLOSED_LOOP_OPS, Op, Var, check_supported, reads_major_time
from mbd.pybackend import tick_threshold
from mbd.schedule import ExternalCall, tick_plan
from mbd.types import DOUBLE

#: the C names of the RK4 stage times, by stage time (fraction of the tick)
_STAGE_TIME = {Fraction(0): "t", Fraction(1, 2): "t_h", Fraction(1): "t_1"}


def _reads_in_place(op: Op) -> bool:
    """A read of a continuous state names the state itself: it changes only in phase 3, after
    every reader of the tick. A discrete state read is a local of its own, set at the hits of
    its block, as in the Python backend: between hits it holds the value of the last hit (the
    state may have been updated since), and every commit of the tick reads the values of before
    the update phase."""
    return op.kind == "state" and op.attrs["state"].kind == "continuous"


def _component_calls(call: ExternalCall, code: "ComponentCode", p: Program, names: dict[int, str]) -> list[str]:
    """The plan's call of a component: the inputs written, the step functions of its rates called
    (fastest first), the outputs read back. Ports are matched to struct members by name. A step
    function of another rate is not called: none of the component's code is live there."""
    suffix_of = {(r.period, r.offset): r.suffix for r in code.rates}
    wanted = [(p.rates[ri].period, p.rates[ri].offset) for ri in call.rates]
    missing = [str(p.rates[ri]) for ri, key in zip(call.rates, wanted) if key not in suffix_of]
    if missing:
        raise CodegenError(f"{call.component}: its generated code {code.name} has no step function for "
                           f"{', '.join(missing)}")
    in_member = {f.model_name: f.name for f in code.inputs}
    out_var = {n: v for outs in call.outports for n, v in outs}
    lines = [f"        /* {c_comment(call.component)}: the generated ECU code */"]
    for port, v in call.inports:
        lines.append(f"        {code.name}_in.{in_member[port]} = {names[v.id]};")
    for ri, key in zip(call.rates, wanted):
        lines.append(f"        if (h{ri}) {{")
        lines.append(f"            {code.name}_step_{suffix_of[key]}(&{code.name}_s, &{code.name}_cal_default, "
                     f"&{code.name}_in, &{code.name}_out);")
        lines.append("        }")
    for field in code.outputs:
        if field.model_name in out_var:
            lines.append(f"        {names[out_var[field.model_name].id]} = {code.name}_out.{field.name};")
    return lines


def integer_signals(p: Program) -> list[int]:
    """The indices of the logged signals that are not floating point (fixed point, integer,
    boolean), in logging order: the rows of ``<name>_run_split``'s ``stored`` log."""
    return [i for i, sig in enumerate(p.signals) if not sig.var.type.is_float]


def print_closed_loop(p: Program, name: str | None = None,
                      components: "dict[str, ComponentCode] | None" = None) -> str:
    """C99 source of ``<name>_run`` for a closed-loop program compiled with a fixed RK4 step
    (``mbd.compiler.compile_model(model, mode, solver_step=dt)``; the RK4 step is the base tick).

    ``components`` maps component paths to their generated C (``codegen.cprint``): those
    components are not printed from the IR but called through their own ``<comp>_step_<rate>``
    functions (compile the unit with their ``.c`` files), which makes the run a software-in-the-loop
    run of the ECU code, all in C.

    The tick is the program's tick plan (:func:`mbd.schedule.tick_plan`) with ``components``
    external, printed: nothing about rates, order, commits or stages is decided here."""
    check_supported(p, C_CLOSED_LOOP_OPS, "C closed loop")
    components = components or {}
    cname = c_identifier(name or p.name)
    plan = tick_plan(p, components)
    num, den = p.base_tick.numerator, p.base_tick.denominator
    h = float(p.base_tick)

    names: dict[int, str] = {}
    decls: dict[str, str] = {}

    def declare(v: Var, cname_: str) -> None:
        names[v.id] = cname_
        decls[cname_] = ctype(v.type)

    state_name = {s.id: f"s{s.id}" for s in p.states}
    for c in p.blocks:
        for op in c.output_ops + c.update_ops + c.derivative_ops:
            if op.dst is not None:
                if _reads_in_place(op):
                    names[op.dst.id] = state_name[op.attrs["state"].id]
                elif op.kind == "time":
                    names[op.dst.id] = "t"
                elif op.kind == "input":
                    raise CodegenError(f"{op.origin}: a closed loop has no inputs")
                else:
                    declare(op.dst, f"v{op.dst.id}")
    for code in components.values():
        if code.name == cname:
            # both would define <name>_lut_<n> (and the component's <name>_* functions would read
            # as the loop's): refuse rather than print one translation unit that cannot compile
            raise CodegenError(f"the closed loop {cname!r} and its component {code.name!r} have the same C name")
    pr = _Printer(names, cname)
    lines: list[str] = []
    # the hoisted double constants, for the comparisons of the tick's time with one
    known = {op.dst.id: op.attrs["value"] for op in plan.hoisted
             if op.kind == "const" and op.dst is not None and op.dst.type == DOUBLE}

    def tick_comparison(op: Op, printer: _Printer) -> str | None:
        """``t cmp c`` (a Step's switch) on the tick count, ``k >= K``: no time computed for it
        (``mbd.pybackend.tick_threshold``; t itself is left to the compiler's dead-code removal)."""
        if op.kind != "cmp" or any(a.type != DOUBLE for a in op.args):
            return None
        a, b = (printer.names.get(x.id) for x in op.args)
        cmp = str(op.attrs["op"])
        if a == "t" and op.args[1].id in known:
            c = known[op.args[1].id]
        elif b == "t" and op.args[0].id in known:
            c = known[op.args[0].id]
            cmp = {"<": ">", "<=": ">=", ">": "<", ">=": "<="}.get(cmp, cmp)
        else:
            return None
        found = tick_threshold(cmp, c, num, den)
        return None if found is None else f"k {found[0]} INT64_C({found[1]})"

    def emit(op: Op, printer: _Printer, indent: str = "    ", hoisting: bool = False) -> None:
        if op.dst is None or op.kind == "time" or _reads_in_place(op) or (plan.is_hoisted(op) and not hoisting):
            return
        if printer is pr and (cond := tick_comparison(op, printer)) is not None:
            lines.append(f"{indent}{printer.names[op.dst.id]} = {cond};")
            return
        if op.kind == "state":
            lines.append(f"{indent}{printer.names[op.dst.id]} = {state_name[op.attrs['state'].id]};")
            return
        if op.kind == "param":
            lines.append(f"{indent}{printer.names[op.dst.id]} = {literal(op.attrs['param'].stored, op.dst.type)};")
            return
        lines.append(f"{indent}{printer.names[op.dst.id]} = {printer.expr(op)};")

    # ---- before the loop: the hoisted constants and calibrations, then the constant blocks
    for op in plan.hoisted:
        emit(op, pr, hoisting=True)
    for step in plan.constant:
        lines.append(f"    /* {c_comment(step.path)} (constant) */")
        for op in step.ops:
            emit(op, pr)
    body: list[str] = []
    lines_before = lines
    lines = body
    body.append("        const double t = (double)(k * INT64_C(%d)) / %d.0;" % (num, den))
    for g in plan.guards:
        cond = f"k % {g.period} == 0" if g.offset == 0 else f"k >= {g.offset} && (k - {g.offset}) % {g.period} == 0"
        body.append(f"        const bool h{g.rate} = {cond};")
    current: Rate | None = None
    for item in plan.outputs:
        if isinstance(item, ExternalCall):
            if current is not None and current.is_discrete:
                body.append("        }")
            current = None
            body.extend(_component_calls(item, components[item.component], p, names))
            continue
        ops = [op for op in item.ops if op.dst is not None and op.kind != "time" and not _reads_in_place(op)]
        if not ops:
            continue
        if item.rate != current:
            if current is not None and current.is_discrete:
                body.append("        }")
            current = item.rate
            if item.rate.is_discrete:
                body.append(f"        if (h{item.rate.index}) {{")
        ind = "            " if item.rate.is_discrete else "        "
        body.append(f"{ind}/* {c_comment(item.path)} */")
        for op in ops:
            emit(op, pr, ind)
    if current is not None and current.is_discrete:
        body.append("        }")
    row_of = {i: j for j, i in enumerate(integer_signals(p))}
    for i, sig in enumerate(p.signals):
        v = names[sig.var.id]
        if i not in row_of:
            body.append(f"        log[{i} * (n_ticks + 1) + k] = (double){v};")
            continue
        t = sig.var.type
        real = f"(double){v}" if not t.is_fixed or t.frac == 0 else f"(double){v} * {literal(2.0 ** -t.frac, DOUBLE)}"
        body.append("        if (stored != NULL) {")
        body.append(f"            stored[{row_of[i]} * (n_ticks + 1) + k] = (int64_t){v};")
        body.append(f"            log[{i} * (n_ticks + 1) + k] = {real};")
        body.append("        } else {")
        body.append(f"            log[{i} * (n_ticks + 1) + k] = (double){v};")
        body.append("        }")
    body.append("        if (k == n_ticks) {")
    body.append("            break;")
    body.append("        }")
    for group in plan.updates:
        body.append(f"        if (h{group.rate}) {{")
        for step in group.steps:
            body.append(f"            /* {c_comment(step.path)} (update) */")
            for op in step.ops:
                emit(op, pr, "            ")
        # a discrete state read is a local, copied at its block's hit, before any write: the
        # plan's snapshots are met by construction (no commit reads a state in place)
        for cm in group.commits:
            body.append(f"            {state_name[cm.state.id]} = {names[cm.value.id]};")
        body.append("        }")
    cp = plan.continuous
    if cp is not None:
        # a slice value that reads neither a continuous state nor the stage time (directly or
        # through another) is the same in every stage: stages 2 to 4 read the output phase's or
        # stage 1's (the Python backend does the same; a compiler may not merge two sin() calls)
        varying: set[int] = set()
        for op in cp.slice:
            if op.dst is not None and (_reads_in_place(op) or (op.kind == "time" and not reads_major_time(op))
                                       or any(a.id in varying for a in op.args)):
                varying.add(op.dst.id)
        body.append("        /* continuous integration: classical RK4 over one tick */")
        body.append(f"        const double t_h = (double)((2 * k + 1) * INT64_C({num})) / {2 * den}.0;")
        body.append(f"        const double t_1 = (double)((k + 1) * INT64_C({num})) / {den}.0;")
        for stage, after in zip(cp.stages, cp.stages[1:] + (None,)):
            suffix = "" if stage.number == 1 else f"_{stage.number}"
            # a stage's values get names of their own; its state reads are the stage's states and
            # its time reads the stage's time, except a discontinuous source's (the tick's t)
            stage_names = dict(names)
            for vid in cp.stage_vars & varying:
                stage_names[vid] = names[vid] + suffix
            for op in cp.slice:
                if op.dst is None:
                    continue
                if op.kind == "state" and stage.number > 1:
                    stage_names[op.dst.id] = f"x{op.attrs['state'].id}_{stage.number}"
                elif op.kind == "time":
                    stage_names[op.dst.id] = "t" if reads_major_time(op) else _STAGE_TIME[stage.time]
            sp = _Printer(stage_names, cname)
            sp.tables, sp.table_of_op = pr.tables, pr.table_of_op
            for op in stage.ops:
                if stage.number > 1 and op.dst is not None and op.dst.id not in varying:
                    continue   # the same in every stage: computed once (above)
                if op.dst is not None and op.kind not in ("state", "time", "const", "param"):
                    decls.setdefault(stage_names[op.dst.id], ctype(op.dst.type))
                emit(op, sp, "        ")
            pr.helpers |= sp.helpers
            for s, d in zip(cp.states, cp.derivatives):
                body.append(f"        const double d{s.id}_{stage.number} = {stage_names[d.id]};")
            if after is not None:
                cc = float(after.time) * h
                for s in cp.states:
                    body.append(f"        const double x{s.id}_{after.number} = {state_name[s.id]} + {cc!r} * "
                                f"d{s.id}_{stage.number};")
        for s in cp.states:
            body.append(f"        {state_name[s.id]} = {state_name[s.id]} + {h / 6!r} * "
                        f"(d{s.id}_1 + 2.0 * (d{s.id}_2 + d{s.id}_3) + d{s.id}_4);")
    out = [f"/* {c_comment(p.name)}: the closed loop as one C unit (generated by mbd; do not edit) */",
           "#include <stdint.h>", "#include <stdbool.h>", "#include <stddef.h>", "#include <math.h>", '#include "mbd_target.h"',
           '#include "mbd_fixpt.h"', *[f'#include "{code.name}.h"' for code in components.values()], "",
           f"int64_t {cname}_run(int64_t n_ticks, double *log, double *final_states);",
           f"int64_t {cname}_run_split(int64_t n_ticks, double *log, int64_t *stored, double *final_states);", "",
           *[t + "\n" for t in pr.tables],
           f"int64_t {cname}_run(int64_t n_ticks, double *log, double *final_states)", "{",
           f"    return {cname}_run_split(n_ticks, log, NULL, final_states);", "}", "",
           f"int64_t {cname}_run_split(int64_t n_ticks, double *log, int64_t *stored, double *final_states)", "{"]
    if not row_of:
        out.append("    (void)stored;  /* no fixed-point or integer signal is logged */")
    for s in p.states:
        out.append(f"    {ctype(s.type)} {state_name[s.id]} = {literal(s.init, s.type)};  "
                   f"/* {c_comment(s.origin + '/' + s.name)} */")
    for code in components.values():
        out.append(f"    {code.name}_state_t {code.name}_s;")
        out.append(f"    {code.name}_in_t {code.name}_in = {{0}};")
        out.append(f"    {code.name}_out_t {code.name}_out = {{0}};")
        out.append(f"    {code.name}_init(&{code.name}_s);")
    for n, ct in decls.items():
        zero = "0.0" if ct in ("double", "float") else ("false" if ct == "bool" else "0")
        out.append(f"    {ct} {n} = {zero};")
    out += lines_before
    out.append("    int64_t k;")
    out.append("    for (k = 0; k <= n_ticks; ++k) {")
    out += body
    out.append("    }")
    for i, s in enumerate(p.states):
        out.append(f"    final_states[{i}] = (double){state_name[s.id]};")
    out.append("    return k;")
    out.append("}")
    return "\n".join(out) + "\n"
