"""A whole closed loop (plants, components, scenario sources) as one C function, for fast runs.

The double-precision backend: the same printer as the components (``codegen.cprint``) prints every
op, including the continuous plants, and the tick procedure of ``docs/simulation.md`` is printed
around them exactly as the Python backend runs it (``mbd.pybackend``): outputs of the due blocks in
sorted order, logging, the discrete updates committed together, then one RK4 step whose stages,
stage times and association are the Python backend's. With ``-ffp-contract=off`` (no fused
multiply-add) and the same libm, the C run is bit-identical to MIL, which is what lets a SIL run
compare a fixed-point controller bit for bit even though its inputs come from a double plant.

The generated unit defines::

    int64_t <name>_run(int64_t n_ticks, double *log, double *final_states);

``log`` holds ``n_signals * (n_ticks + 1)`` doubles, signal-major (a fixed-point signal is logged as
its stored integer, exactly); ``final_states`` receives the states at ``t_end`` (stored values).
"""
from __future__ import annotations

from codegen.ccode import ComponentCode
from codegen.cast import CIdent, stmt_lines
from codegen.cprint import _Printer, ctype, literal, snapshot_commits
from codegen.names import c_comment, c_identifier
from mbd.compiler import BlockRole, Program, Rate
from mbd.errors import CodegenError
from mbd.ir import Op, Var
from mbd.pybackend import derivative_slice, derivative_values, split_program


def _component_calls(path: str, code: "ComponentCode", p: Program, names: dict[int, str]) -> list[str]:
    """The inputs written, the due step functions called (fastest first), the outputs read back."""
    io = p.component_io[path]
    out_var = dict(io.outports)
    rate_index = {(r.period, r.offset): i for i, r in enumerate(p.rates)}
    lines = [f"        /* {c_comment(path)}: the generated ECU code */"]
    for field, (_, v) in zip(code.inputs, io.inports):
        lines.append(f"        {code.name}_in.{field.name} = {names[v.id]};")
    for rate in code.rates:
        ri = rate_index[(rate.period, rate.offset)]
        lines.append(f"        if (h{ri}) {{")
        lines.append(f"            {code.name}_step_{rate.suffix}(&{code.name}_s, &{code.name}_cal_default, "
                     f"&{code.name}_in, &{code.name}_out);")
        lines.append("        }")
    for field in code.outputs:
        lines.append(f"        {names[out_var[field.model_name].id]} = {code.name}_out.{field.name};")
    return lines


class _StageNames(dict):
    """Var names for one RK4 stage: continuous values get the stage's suffix."""

    def __init__(self, base: dict[int, str], cont: set[int], suffix: str):
        super().__init__(base)
        for i in cont:
            if i in base:
                self[i] = base[i] + suffix


def print_closed_loop(p: Program, name: str | None = None,
                      components: "dict[str, ComponentCode] | None" = None) -> str:
    """C99 source of ``<name>_run`` for a closed-loop program compiled with a fixed RK4 step
    (``mbd.compiler.compile_model(model, mode, solver_step=dt)``; the RK4 step is the base tick).

    ``components`` maps component paths to their generated C (``codegen.cprint``): those
    components are not printed from the IR but called through their own ``<comp>_step_<rate>``
    functions (compile the unit with their ``.c`` files), which makes the run a software-in-the-loop
    run of the ECU code, all in C."""
    components = components or {}
    cname = c_identifier(name or p.name)
    replaced = {id(c) for c in p.blocks if c.component in components
                and c.role is not BlockRole.BOUNDARY_INPORT}
    last_of = {c.component: j for j, c in enumerate(p.blocks) if id(c) in replaced}
    _, cont_blocks, timed = split_program(p)
    consts = [c for c in p.blocks if c.rate.is_constant]
    cstates = p.continuous_states
    num, den = p.base_tick.numerator, p.base_tick.denominator
    h = float(p.base_tick)
    rate_ticks = [p.rate_ticks(r) for r in p.rates]

    names: dict[int, str] = {}
    decls: dict[str, str] = {}

    def declare(v: Var, cname_: str) -> None:
        names[v.id] = cname_
        decls[cname_] = ctype(v.type)

    state_name = {s.id: f"s{s.id}" for s in p.states}
    for c in p.blocks:
        for op in c.output_ops + c.update_ops + c.derivative_ops:
            if op.dst is not None:
                if op.kind == "state":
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

    hoisted: set[int] = set()

    def emit(op: Op, printer: _Printer, indent: str = "    ") -> None:
        if op.dst is None or op.kind in ("state", "time") or id(op) in hoisted:
            return
        if op.kind == "param":
            lines.append(f"{indent}{printer.names[op.dst.id]} = {literal(op.attrs['param'].stored, op.dst.type)};")
            return
        lines.append(f"{indent}{printer.names[op.dst.id]} = {printer.expr(op)};")

    # ---- before the loop: constants and calibrations (except the outputs of blocks at an offset
    # rate, which read 0 until their first hit), then the constant blocks
    pinned = {v.id for c in p.blocks if c.rate.is_discrete and rate_ticks[c.rate.index][1] > 0
              for v in c.outputs.values()}
    for c in p.blocks:
        for op in c.output_ops + c.update_ops + c.derivative_ops:
            if op.kind in ("const", "param") and op.dst.id not in pinned:
                emit(op, pr)
                hoisted.add(id(op))
    for c in consts:
        lines.append(f"    /* {c_comment(c.path)} (constant) */")
        for op in c.output_ops:
            emit(op, pr)
    body: list[str] = []
    lines_before = lines
    lines = body
    body.append("        const double t = (double)(k * INT64_C(%d)) / %d.0;" % (num, den))
    for i, (per, off) in enumerate(rate_ticks):
        cond = f"k % {per} == 0" if off == 0 else f"k >= {off} && (k - {off}) % {per} == 0"
        body.append(f"        const bool h{i} = {cond};")
    current = None
    for c in timed:
        if c.rate.is_constant:
            continue
        if id(c) in replaced:
            if last_of[c.component] == p.blocks.index(c):
                if current is not None and current.is_discrete:
                    body.append("        }")
                current = None
                body.extend(_component_calls(c.component, components[c.component], p, names))
            continue
        ops = [op for op in c.output_ops if op.dst is not None and op.kind not in ("state", "time")]
        if not ops:
            continue
        if c.rate != current:
            if current is not None and current.is_discrete:
                body.append("        }")
            current = c.rate
            if c.rate.is_discrete:
                body.append(f"        if (h{c.rate.index}) {{")
        ind = "            " if c.rate.is_discrete else "        "
        body.append(f"{ind}/* {c_comment(c.path)} */")
        for op in ops:
            emit(op, pr, ind)
    if current is not None and current.is_discrete:
        body.append("        }")
    for i, sig in enumerate(p.signals):
        body.append(f"        log[{i} * (n_ticks + 1) + k] = (double){names[sig.var.id]};")
    body.append("        if (k == n_ticks) {")
    body.append("            break;")
    body.append("        }")
    for ri in range(len(rate_ticks)):
        group = [c for c in timed if c.rate == Rate.discrete(ri) and c.update_ops and id(c) not in replaced]
        if not group:
            continue
        body.append(f"        if (h{ri}) {{")
        commits = []
        for c in group:
            body.append(f"            /* {c_comment(c.path)} (update) */")
            for op in c.update_ops:
                if op.kind == "update":
                    commits.append((CIdent(state_name[op.attrs["state"].id]), CIdent(names[op.args[0].id])))
                else:
                    emit(op, pr, "            ")
        state_ctypes = {CIdent(state_name[st.id]): ctype(st.type) for st in p.states}
        body.extend(ln for st in snapshot_commits(commits, state_ctypes) for ln in stmt_lines(st, 3))
        body.append("        }")
    if cstates:
        deriv_of = derivative_values(cont_blocks, cstates)
        stage_ops = derivative_slice(cont_blocks, deriv_of)
        derivative_only = {id(op) for c in cont_blocks for op in c.derivative_ops}
        cont = {op.dst.id for c in cont_blocks for op in c.output_ops + c.derivative_ops
                if op.dst is not None and op.kind not in ("const", "param")}
        body.append("        /* continuous integration: classical RK4 over one tick */")
        body.append(f"        const double t_h = (double)((2 * k + 1) * INT64_C({num})) / {2 * den}.0;")
        body.append(f"        const double t_1 = (double)((k + 1) * INT64_C({num})) / {den}.0;")
        for stage in (1, 2, 3, 4):
            suffix = "" if stage == 1 else f"_{stage}"
            stage_names = _StageNames(names, cont, suffix)
            for s in cstates:
                if stage > 1:
                    stage_names_state = f"x{s.id}_{stage}"
                    for c in cont_blocks:
                        for op in c.output_ops + c.derivative_ops:
                            if op.kind == "state" and op.attrs["state"].id == s.id and op.dst is not None:
                                stage_names[op.dst.id] = stage_names_state
            tname = {1: "t", 2: "t_h", 3: "t_h", 4: "t_1"}[stage]
            for c in cont_blocks:
                for op in c.output_ops + c.derivative_ops:
                    if op.kind == "time" and op.dst is not None:
                        # a discontinuous source reads the major-step time t in every stage
                        # (docs/simulation.md), as mbd.pybackend._rk4 does
                        stage_names[op.dst.id] = "t" if op.attrs.get("major") else tname
            sp = _Printer(stage_names, cname)
            sp.tables, sp.table_of_op = pr.tables, pr.table_of_op
            ops = [op for op in stage_ops if id(op) in derivative_only] if stage == 1 else stage_ops
            for op in ops:
                if op.dst is not None and op.kind not in ("state", "time", "const", "param"):
                    decls.setdefault(stage_names[op.dst.id], ctype(op.dst.type))
                emit(op, sp, "        ")
            pr.helpers |= sp.helpers
            for s in cstates:
                body.append(f"        const double d{s.id}_{stage} = {stage_names[deriv_of[s.id].id]};")
            if stage < 4:
                cc = h / 2 if stage < 3 else h
                for s in cstates:
                    body.append(f"        const double x{s.id}_{stage + 1} = {state_name[s.id]} + {cc!r} * d{s.id}_{stage};")
        for s in cstates:
            body.append(f"        {state_name[s.id]} = {state_name[s.id]} + {h / 6!r} * "
                        f"(d{s.id}_1 + 2.0 * (d{s.id}_2 + d{s.id}_3) + d{s.id}_4);")
    out = [f"/* {c_comment(p.name)}: the closed loop as one C unit (generated by mbd; do not edit) */",
           "#include <stdint.h>", "#include <stdbool.h>", "#include <math.h>", '#include "mbd_target.h"',
           '#include "mbd_fixpt.h"', *[f'#include "{code.name}.h"' for code in components.values()], "",
           f"int64_t {cname}_run(int64_t n_ticks, double *log, double *final_states);", "",
           *[t + "\n" for t in pr.tables],
           f"int64_t {cname}_run(int64_t n_ticks, double *log, double *final_states)", "{"]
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
