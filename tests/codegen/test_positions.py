"""Step bodies as nodes, and the positions the printer records while printing ``<comp>.c``
(``codegen.package.ComponentPositions``), checked against an independent reading of the file: the
scanner of ``locate_blocks``/``locate_functions`` and, where gcc is installed, pycparser."""
from __future__ import annotations

import re
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from codegen.cast import (CAssign, CBinary, CComment, CDecl, CIdent, CIf, CLiteral, CMember, CText, Trace)
from codegen.ccode import ComponentCode, CRate
from codegen.names import NameTable, c_comment, c_identifier
from codegen.package import (generate_ecu, locate_blocks, locate_functions,
                             recorded_positions)
from codegen.profiles import HOST_X86_64
from codegen.ecu import ECU
from mbd.errors import CodegenError
from models.ecus import ECUS

# sibling test modules: pytest's default (prepend) import mode puts this folder on sys.path
from test_generated import kitchen_sink
from test_package import _field, two_component_ecu
from test_traceability import _enclosing, _functions_by_pycparser

REPO = Path(__file__).resolve().parents[2]


def node_printer(program, profile) -> ComponentCode:
    """A stand-in printer: a traced block comment, a local, an output
    written under a condition on the first state (a nested block) and nothing read from ``cal``
    or ``in``; its initializers carry their stored values."""
    name = c_identifier(program.name)
    ins, outs, sts, cals = NameTable(), NameTable(), NameTable(), NameTable()
    inputs = tuple(_field(n, v.type, u, ins) for n, v, u in program.inputs)
    outputs = tuple(_field(n, v.type, u, outs) for n, v, u in program.outputs)

    def init(q, t):
        return CText(str(int(q)), CLiteral(str(int(q)), int(q), t))
    states = tuple(_field(f"{s.origin}/{s.name}", s.type, s.unit, sts, init=init(s.init, s.type))
                   for s in program.states)
    calibrations = tuple(_field(p.name, p.type, p.unit, cals, init=init(p.stored, p.type), value=p.value)
                         for p in program.params)
    block = program.states[0].origin if program.states else program.blocks[-1].path
    rates = []
    for r in program.rates:
        suffix = f"{round(r.period * 1000)}ms"
        body = [CComment(f"{c_comment(block)} [T-1]", Trace(c_comment(block), "output", ("T-1",))),
                CDecl("int16_t", "zero", CLiteral("0", 0))]
        if states and outputs:
            body.append(CIf(CBinary(">", CMember("s", states[0].name), CLiteral("0", 0)),
                            (CAssign(CMember("out", outputs[0].name), CIdent("zero")),)))
        rates.append(CRate(suffix, r.period, r.offset, 0, tuple(body)))
    return ComponentCode(name, program.name, inputs, outputs, states, calibrations, tuple(rates),
                         requirements={block: ("T-1",)})


def test_a_body_is_laid_out_from_its_nodes(tmp_path):
    gen = generate_ecu(two_component_ecu(), tmp_path, node_printer)
    lines = (gen.path / "fast.c").read_text().splitlines()
    start = lines.index("void fast_step_10ms(fast_state_t *s, const fast_cal_t *cal,")
    assert lines[start:start + 11] == [
        "void fast_step_10ms(fast_state_t *s, const fast_cal_t *cal,",
        "                    const fast_in_t *in, fast_out_t *out)",
        "{",
        "    (void)cal;  /* not used at this rate */",   # the body reads s and out only
        "    (void)in;   /* not used at this rate */",
        "    /* fast/delay [T-1] */",
        "    const int16_t zero = 0;",
        "    if (s->fast_delay_x > 0) {",
        "        out->y = zero;",
        "    }",
        "}"]
    # the stored value the initializer carries gives the real value of the comment: 0.25 in sfix16_En8
    assert "    s->fast_delay_x = 64;  /* fast/delay/x: initial value 0.25 [T-1] */" in lines


@pytest.mark.sil  # generating the ECU measures its object sizes with the C compiler
@pytest.mark.parametrize("printer", ["nodes", "real"])
def test_recorded_positions_agree_with_the_file(tmp_path, printer):
    if printer == "nodes":
        gen, comp = generate_ecu(two_component_ecu(), tmp_path, node_printer), "fast"
    else:
        gen, comp = generate_ecu(ECU("sink_host", HOST_X86_64, [kitchen_sink]), tmp_path), "sink"
    pos = gen.positions[comp]
    source = (gen.path / f"{comp}.c").read_text().splitlines()
    # functions: each span's lines are what it says (and below, the C parser agrees)
    assert pos.functions == tuple(locate_functions(gen.path, comp, pos))
    for f in pos.functions:
        assert f.name + "(" in source[f.line - 1] and source[f.body_start - 2] == "{" \
            and source[f.body_end - 1] == "}"
    if printer == "real":
        assert any(f.name.startswith("sink_lut_") for f in pos.functions)
    # blocks: every whole-line block comment of the steps (found here by reading the text, as an
    # independent account) and nothing else, line for line
    assert list(pos.blocks) == locate_blocks(gen.path, comp, pos)
    inside = {f.name: range(f.body_start, f.body_end) for f in pos.functions}
    comments = [i for i, line in enumerate(source, start=1) if re.fullmatch(r"    /\* [^ ]+( \(update\))?( \[.*\])? \*/", line)
                and any(i in r for n, r in inside.items() if n.startswith(comp + "_step_"))]
    assert [b.line for b in pos.blocks if b.kind in ("output", "update")] == comments
    for b in pos.blocks:
        assert b.block.split("/")[-1] in source[b.line - 1] or b.kind == "component"
    assert {b.kind for b in pos.blocks} == {"component", "init", "output"}
    assert len(pos.blocks) > (2 if printer == "nodes" else 15)
    if shutil.which("gcc"):
        functions = _functions_by_pycparser(gen.path, comp, HOST_X86_64, tmp_path)
        assert [(f.line, f.name) for f in pos.functions] == functions
        for b in pos.blocks[1:]:
            assert _enclosing(functions, b.line) == b.function


def test_positions_are_recomputed_for_a_committed_folder_and_refused_when_stale(tmp_path):
    committed = REPO / "generated_c" / "adas"
    pos = recorded_positions(ECUS["adas"], committed, "cruise_ctrl")
    lines = (committed / "cruise_ctrl.c").read_text().splitlines()
    assert [f.name for f in pos.functions] == ["cruise_ctrl_init", "cruise_ctrl_step_10ms"]
    assert all(lines[f.line - 1].startswith(f"void {f.name}(") for f in pos.functions)
    assert [(b.block, b.kind) for b in pos.blocks if b.kind in ("output", "update")] == \
        [("cruise_ctrl/error", "output"), ("cruise_ctrl/pi", "output"), ("cruise_ctrl/pi", "update")]
    stale = tmp_path / "adas"
    shutil.copytree(committed, stale)
    c_file = stale / "cruise_ctrl.c"
    c_file.write_text(c_file.read_text().replace("cruise_ctrl_init", "cruise_ctrl_init ", 1))
    with pytest.raises(CodegenError, match="not what the model prints now"):
        recorded_positions(ECUS["adas"], stale, "cruise_ctrl")
    with pytest.raises(CodegenError, match="no component 'nope'"):
        recorded_positions(ECUS["adas"], committed, "nope")


def test_a_body_given_as_text_is_refused(tmp_path):
    """Statements are nodes: text would have to be read back to be laid out, which nothing does."""
    def printer(program, profile):
        code = node_printer(program, profile)
        return replace(code, rates=tuple(replace(r, body=("out->y = 0;",)) for r in code.rates))
    with pytest.raises(CodegenError, match=r"fast_step_10ms: a statement of the body is str 'out->y = 0;'"):
        generate_ecu(two_component_ecu(), tmp_path, printer)
    assert not (tmp_path / "sched").exists()


def test_each_block_comment_has_the_region_of_its_statements(tmp_path):
    gen = generate_ecu(ECU("sink_host", HOST_X86_64, [kitchen_sink]), tmp_path)
    pos = gen.positions["sink"]
    source = (gen.path / "sink.c").read_text().splitlines()
    comments = {(b.line, b.block, b.kind, b.function) for b in pos.blocks if b.kind in ("output", "update")}
    assert {(r.start, r.block, r.kind, r.function) for r in pos.regions} == comments
    spans = {f.name: f for f in pos.functions}
    for r in pos.regions:
        assert spans[r.function].body_start <= r.start < r.end <= spans[r.function].body_end
        # after its comment, a region holds statements only: no other comment starts in it
        assert all(not source[n - 1].lstrip().startswith("/*") for n in range(r.start + 1, r.end)), r
    ordered = sorted(pos.regions, key=lambda r: r.start)
    assert all(a.end <= b.start for a, b in zip(ordered, ordered[1:]))
    adas = generate_ecu(ECUS["adas"], tmp_path / "adas").positions["cruise_ctrl"]
    lines = (tmp_path / "adas" / "adas" / "cruise_ctrl.c").read_text().splitlines()
    (error,) = [r for r in adas.regions if r.block == "cruise_ctrl/error"]
    assert any("const int16_t error_v = " in lines[n - 1] for n in range(error.start, error.end))
