"""Requirement IDs in the generated C (``traces``) and where each block's code is
(``codegen.package.locate_blocks``)."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from codegen.cast import statements_text
from codegen.ccode import ComponentCode
from codegen.cprint import print_component, trace_requirements
from codegen.names import requirement_ids, requirement_tag
from codegen.package import (BlockLocation, check_ecu, generate_ecu, locate_blocks, locate_functions,
                             recorded_positions, recorded_traces)
from codegen.profiles import HOST_X86_64
from mbd.blocks import Gain, UnitDelay
from mbd.compiler import component_interface
from mbd.diagram import Component, Diagram
from mbd.errors import CodegenError
from codegen.ecu import ECU
from models.ecus import ECUS

# a sibling test module: pytest's default (prepend) import mode puts this folder on sys.path
from test_generated import kitchen_sink
from test_package import stand_in_printer, two_component_ecu

REPO = Path(__file__).resolve().parents[2]
COMMITTED = REPO / "generated_c"
TRACES = {"cruise_ctrl/pi": ("CC-UNIT-001", "CC-SW-002", "CC-SW-002"), "cruise_ctrl": ["CC-SYS-001"],
          "cruise_ctrl/nonexistent": ["CC-SW-099"], "other_comp/pi": ["XX-1"]}


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def traced(tmp_path_factory):
    return generate_ecu(ECUS["adas"], tmp_path_factory.mktemp("traced"), traces=TRACES)


# ===================================================================== no traces: nothing changes
def _untraced(tree: dict[str, bytes]) -> tuple[dict[str, bytes], dict]:
    """A generated folder with its requirement IDs taken out: the header lines, the bracketed IDs at
    the end of comments and the manifest's requirements (and file hashes, which follow the bytes)."""
    files = {}
    for name, data in tree.items():
        if name != "manifest.json":
            text = re.sub(r" \* Requirements of .*\n", "", data.decode())
            files[name] = re.sub(r" \[[A-Za-z0-9_.-]+(?:, [A-Za-z0-9_.-]+)*\](?= \*/)", "", text).encode()
    manifest = json.loads(tree["manifest.json"])
    for c in manifest["components"]:
        c["requirements"] = {}
    manifest.pop("files")
    return files, manifest


@pytest.mark.parametrize("traces", [None, {}, {"other_comp/pi": ["XX-1"]}, {"cruise_ctrl/pid": ["XX-2"]}])
def test_without_traces_for_the_component_the_output_is_the_committed_one(tmp_path, traces):
    gen = generate_ecu(ECUS["adas"], tmp_path, traces=traces)
    assert gen.components[0].requirements == {}
    fresh, committed = _tree(gen.path), _tree(COMMITTED / "adas")
    if not any(c["requirements"] for c in json.loads(committed["manifest.json"])["components"]):
        assert fresh == committed          # byte for byte: the committed output carries no traces
        assert check_ecu(ECUS["adas"], COMMITTED, traces=traces) == []
    else:                                  # committed with traces (mbd codegen reads requirements/)
        assert _untraced(fresh) == _untraced(committed) and _untraced(fresh)[0] == \
            {n: d for n, d in fresh.items() if n != "manifest.json"}


def test_taking_the_ids_out_of_traced_output_gives_the_untraced_output(traced, tmp_path):
    plain = _tree(generate_ecu(ECUS["adas"], tmp_path).path)
    assert _untraced(_tree(traced.path)) == _untraced(plain)
    assert _untraced(plain)[0] == {n: d for n, d in plain.items() if n != "manifest.json"}


# ===================================================================== traces in the C and the manifest
def test_block_comments_carry_their_requirement_ids(traced):
    text = (traced.path / "cruise_ctrl.c").read_text()
    lines = text.splitlines()
    # a block's own requirements; one traced to the whole component is only in the headers
    assert "    /* cruise_ctrl/pi [CC-SW-002, CC-UNIT-001] */" in lines
    assert "    /* cruise_ctrl/pi (update) [CC-SW-002, CC-UNIT-001] */" in lines
    assert "    /* cruise_ctrl/error */" in lines
    # the component's own IDs in both file headers, on the line naming the component
    for name in ("cruise_ctrl.c", "cruise_ctrl.h"):
        head = (traced.path / name).read_text().split("*/", 1)[0]
        assert " * Target profile: cortex_m4" in head and " * Requirements of cruise_ctrl: CC-SYS-001.\n" in head, name
    # the state's initial value names its block's IDs
    assert re.search(r"s->pi_xi = .*/\* cruise_ctrl/pi/xi: initial value [0-9.]+ "
                     r"\[CC-SW-002, CC-UNIT-001\] \*/", text)
    # other components' and unknown keys print nothing
    assert "XX-1" not in text and "CC-SW-099" not in text


def test_traced_output_differs_from_the_untraced_one_only_in_comments(traced, tmp_path):
    committed = _tree(generate_ecu(ECUS["adas"], tmp_path).path)
    fresh = _tree(traced.path)
    assert set(fresh) == set(committed)
    changed = sorted(n for n in fresh if fresh[n] != committed[n])
    assert changed == ["cruise_ctrl.c", "cruise_ctrl.h", "manifest.json"]

    def code(b: bytes) -> str:
        return re.sub(r"/\*.*?\*/", "", b.decode(), flags=re.S).replace(" ", "").replace("\n", "")

    for name in ("cruise_ctrl.c", "cruise_ctrl.h"):
        assert code(fresh[name]) == code(committed[name]), name


def test_manifest_lists_the_requirements_and_keeps_the_model_hash(traced, tmp_path):
    m = traced.manifest.to_dict()
    old = generate_ecu(ECUS["adas"], tmp_path).manifest.to_dict()
    assert old["components"][0]["requirements"] == {}
    assert m["components"][0]["requirements"] == {
        "cruise_ctrl": ["CC-SYS-001"], "cruise_ctrl/pi": ["CC-SW-002", "CC-UNIT-001"]}
    assert m == json.loads((traced.path / "manifest.json").read_text())
    # traces are not model semantics: the model hashes stay; the file hashes follow the bytes
    assert m["model_sha256"] == old["model_sha256"]
    assert m["components"][0]["model_sha256"] == old["components"][0]["model_sha256"]
    assert m["files"]["cruise_ctrl.c"]["sha256"] != old["files"]["cruise_ctrl.c"]["sha256"]
    assert m["files"]["adas.c"] == old["files"]["adas.c"]
    assert traced.components[0].requirements["cruise_ctrl"] == ("CC-SYS-001",)
    assert traced.components[0].requirements["cruise_ctrl/pi"] == ("CC-SW-002", "CC-UNIT-001")


def test_traced_generation_is_deterministic_and_checkable(tmp_path, traced):
    again = generate_ecu(ECUS["adas"], tmp_path, traces=dict(reversed(list(TRACES.items()))))
    assert _tree(again.path) == _tree(traced.path)
    assert check_ecu(ECUS["adas"], tmp_path, traces=TRACES) == []
    # the manifest records the traces well enough to regenerate the same bytes
    recorded = recorded_traces(tmp_path / "adas")
    assert recorded["cruise_ctrl"] == ("CC-SYS-001",) and len(recorded) == 2
    assert recorded["cruise_ctrl/pi"] == ("CC-SW-002", "CC-UNIT-001")
    assert check_ecu(ECUS["adas"], tmp_path, traces=recorded_traces(tmp_path / "adas")) == []
    assert recorded_traces(tmp_path / "nowhere") == {}
    stale = check_ecu(ECUS["adas"], tmp_path)
    assert stale[:2] == ["differs: adas/cruise_ctrl.c (from line 6)", "differs: adas/cruise_ctrl.h (from line 6)"]
    assert len(stale) == 3 and stale[2].startswith("differs: adas/manifest.json")


@pytest.mark.tools("gcc")
@pytest.mark.sil
def test_traced_code_still_builds_warning_free(traced, tmp_path):
    strict = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Werror", "-DMBD_HOST_BUILD"]
    r = subprocess.run(["gcc", *strict, "-c", str(traced.path / "cruise_ctrl.c"), "-o", str(tmp_path / "c.o")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_a_printer_without_traces_is_called_as_before(tmp_path):
    plain = generate_ecu(two_component_ecu(), tmp_path / "a", stand_in_printer)
    with_traces = generate_ecu(two_component_ecu(), tmp_path / "b", stand_in_printer, traces={"fast": ["R-1"]})
    assert _tree(plain.path) == _tree(with_traces.path)


# ===================================================================== the IDs are checked
@pytest.mark.parametrize("bad", ["*/ int x; /*", "CC SW 1", "a\nb", "??/", "", "CC-\u00e9", "x/y", "a\\"])
def test_an_id_that_could_inject_into_the_c_is_refused(tmp_path, bad):
    with pytest.raises(CodegenError, match=re.escape(repr(bad))):
        generate_ecu(ECUS["adas"], tmp_path, traces={"cruise_ctrl/pi": ["CC-SW-002", bad]})
    with pytest.raises(CodegenError, match=re.escape(repr(bad))):
        generate_ecu(ECUS["adas"], tmp_path, traces={"cruise_ctrl": [bad]})
    assert not any(tmp_path.iterdir())  # nothing was written


def test_ids_must_be_a_sequence_of_strings():
    with pytest.raises(CodegenError, match="sequence of strings"):
        requirement_ids("CC-SW-002")
    with pytest.raises(CodegenError, match="3"):
        requirement_ids([3])
    with pytest.raises(CodegenError, match="not a block path"):
        trace_requirements(["c/g"], "c", {None: ["A"]})
    assert requirement_ids(["b", "a.1", "a.1", "A_2"]) == ("A_2", "a.1", "b")
    assert requirement_tag([]) == "" and requirement_tag(["B", "A"]) == " [A, B]"


def test_a_printer_returning_unsafe_ids_is_refused(tmp_path):
    def sneaky(program, profile):
        code = stand_in_printer(program, profile)
        return ComponentCode(**{**code.__dict__, "requirements": {program.name: ("*/ evil(); /*",)}})

    with pytest.raises(CodegenError, match="evil"):
        generate_ecu(two_component_ecu(), tmp_path, sneaky)


# ===================================================================== which key covers which block
def test_a_key_covers_its_path_and_the_paths_under_it():
    blocks = ["c/u", "c/sub/g", "c/sub/inner/h", "c/subx", "c/y"]
    assert trace_requirements(blocks, "c", {"c/sub": ["S"], "c/sub/inner": ["I"], "c/sub/g": ["G"]}) == \
        {"c/sub/g": ("G", "S"), "c/sub/inner/h": ("I", "S")}        # not c/subx: a path, not a prefix
    # the component's path covers the component only (its headers), not each block
    assert trace_requirements(blocks, "c", {"c": ["C"], "c/y": ["Y"]}) == {"c": ("C",), "c/y": ("Y",)}
    # a key naming no block here, or a path inside a block, is ignored
    assert trace_requirements(blocks, "c", {"d/u": ["D"], "c/u/x": ["X"], "c/s": ["Z"]}) == {}
    assert trace_requirements(blocks, "c", None) == {} == trace_requirements(blocks, "c", {})
    # a placed component: keys inside the component, or the full model path
    placed = ["cruise/c/g", "cruise/c/h"]
    assert trace_requirements(placed, "cruise/c", {"c/g": ["A"], "cruise/c/h": ["B"], "cruise": ["P"], "c": ["Q"]}) \
        == {"cruise/c": ("P", "Q"), "cruise/c/g": ("A",), "cruise/c/h": ("B",)}
    # trailing slashes do not matter
    assert trace_requirements(blocks, "c", {"c/sub/": ["S"]}) == {"c/sub/g": ("S",), "c/sub/inner/h": ("S",)}


def nested() -> Component:
    c = Component("nest", 0.01)
    u = c.inport("u", "sfix16_En8")
    y = c.outport("y", "sfix16_En8")
    sub = c.add(Diagram("sub"))
    a, b = sub.inport("a"), sub.outport("b")
    g = sub.add(Gain(0.5), "g")
    d = sub.add(UnitDelay(0.0), "d")
    sub.connect(a, g)
    sub.connect(g, d)
    sub.connect(d, b)
    subx = c.add(Gain(0.25), "subx")
    c.connect(u, sub)
    c.connect(sub, subx)
    c.connect(subx, y)
    return c


def test_a_subsystem_key_traces_to_every_block_inside_it():
    p = component_interface(nested(), "fixed").program
    code = print_component(p, traces={"nest/sub": ["SUB-1"], "nest/sub/g": ["G-1"]})
    body = "\n".join(statements_text(code.rates[0].body))
    assert "/* nest/sub/g [G-1, SUB-1] */" in body and "/* nest/subx */" in body
    traces = [st.trace for st in code.rates[0].body if getattr(st, "trace", None)]
    assert ("nest/sub/g", ("G-1", "SUB-1")) in [(t.block, t.requirements) for t in traces]
    # a unit delay prints no statement of its own (only the state commit): no comment in the step,
    # but its IDs are recorded, and its state's initial value carries them
    assert "nest/sub/d" not in body
    assert code.requirements == {"nest/sub/g": ("G-1", "SUB-1"), "nest/sub/d": ("SUB-1",)}
    from codegen.package import render_component
    c_text = render_component(code, HOST_X86_64)["nest.c"]
    assert re.search(r"/\* nest/sub/d/x: initial value 0\.0 \[SUB-1\] \*/", c_text), c_text


def test_a_long_list_of_component_requirements_stays_on_the_line_naming_the_component(tmp_path):
    ids = [f"CC-SYS-{i:03d}" for i in range(40)]
    gen = generate_ecu(ECUS["adas"], tmp_path, traces={"cruise_ctrl": ids})
    header = locate_blocks(gen.path, "cruise_ctrl", gen.positions["cruise_ctrl"])[0]
    assert header.kind == "component" and header.requirements == tuple(ids)
    line = (gen.path / "cruise_ctrl.c").read_text().splitlines()[header.line - 1]
    assert line == f" * Requirements of cruise_ctrl: {', '.join(ids)}."


# ===================================================================== locate_blocks
def _line(folder: Path, loc: BlockLocation) -> str:
    return (folder / loc.file).read_text().splitlines()[loc.line - 1]


def _functions_by_pycparser(folder: Path, component: str, profile, work: Path) -> list[tuple[int, str]]:
    """(first line, name) of every function definition of the file, from the C parser: an
    independent account of which function a line is in."""
    from pycparser import c_ast, c_parser

    from codegen.inspect import preprocess

    ast = c_parser.CParser().parse(preprocess(folder / f"{component}.c", folder, profile, work))
    return sorted((n.decl.coord.line, n.decl.name) for n in ast.ext
                  if isinstance(n, c_ast.FuncDef) and Path(n.decl.coord.file).name == f"{component}.c")


def _enclosing(functions: list[tuple[int, str]], line: int) -> str:
    return [name for first, name in functions if first <= line][-1]


@pytest.mark.parametrize("where", ["fresh", "committed"])
@pytest.mark.sil
def test_locate_blocks_finds_the_cruise_controller_blocks(tmp_path, where):
    folder = generate_ecu(ECUS["adas"], tmp_path).path if where == "fresh" else COMMITTED / "adas"
    # the committed output may carry the IDs mbd codegen took from requirements/
    recorded = recorded_traces(folder)
    locs = locate_blocks(folder, "cruise_ctrl", recorded_positions(ECUS["adas"], folder, "cruise_ctrl"))
    steps = [l for l in locs if l.function == "cruise_ctrl_step_10ms"]
    assert [(l.block, l.kind) for l in steps] == [("cruise_ctrl/error", "output"), ("cruise_ctrl/pi", "output"),
                                                 ("cruise_ctrl/pi", "update")]
    for loc in steps:
        suffix = " (update)" if loc.kind == "update" else ""
        ids = recorded.get(loc.block, ())
        assert _line(folder, loc) == f"    /* {loc.block}{suffix}{requirement_tag(ids)} */"
        assert loc.file == "cruise_ctrl.c" and loc.requirements == ids
    init = [l for l in locs if l.kind == "init"]
    assert [(l.block, l.function) for l in init] == [("cruise_ctrl/pi", "cruise_ctrl_init")]
    assert "s->pi_xi = " in _line(folder, init[0]) and "cruise_ctrl/pi/xi: initial value" in _line(folder, init[0])
    assert init[0].requirements == recorded.get("cruise_ctrl/pi", ())
    assert locs[0].kind == "component" and locs[0].requirements == recorded.get("cruise_ctrl", ())
    if not recorded:
        assert locs[0] == BlockLocation("cruise_ctrl", "cruise_ctrl.c", 1, "", (), "component")
    assert str(steps[1]) == f"cruise_ctrl.c:{steps[1].line} cruise_ctrl_step_10ms"
    if shutil.which("gcc"):
        functions = _functions_by_pycparser(folder, "cruise_ctrl", ECUS["adas"].profile, tmp_path)
        for loc in locs[1:]:
            assert _enclosing(functions, loc.line) == loc.function


def _copy(folder: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "copy" / folder.name
    shutil.copytree(folder, dst)
    return dst


def test_locate_blocks_reports_the_requirement_ids(traced):
    locs = locate_blocks(traced.path, "cruise_ctrl", traced.positions["cruise_ctrl"])
    by = {(l.block, l.kind): l for l in locs}
    pi = ("CC-SW-002", "CC-UNIT-001")
    assert by[("cruise_ctrl", "component")].requirements == ("CC-SYS-001",)
    assert _line(traced.path, by[("cruise_ctrl", "component")]) == " * Requirements of cruise_ctrl: CC-SYS-001."
    assert by[("cruise_ctrl/pi", "output")].requirements == pi
    assert by[("cruise_ctrl/pi", "update")].requirements == pi
    assert by[("cruise_ctrl/pi", "init")].requirements == pi
    assert by[("cruise_ctrl/error", "output")].requirements == ()
    assert _line(traced.path, by[("cruise_ctrl/pi", "output")]) == f"    /* cruise_ctrl/pi [{', '.join(pi)}] */"
    # every location's line names its block and each of its requirements (the traceability matrix)
    for loc in by.values():
        line = _line(traced.path, loc)
        assert loc.block in line and all(i in line for i in loc.requirements), (loc, line)


@pytest.mark.tools("gcc")
@pytest.mark.sil
def test_locate_blocks_on_a_multirate_component_with_lookup_tables(tmp_path):
    """The kitchen sink: two rates, held values, static lookup-table functions whose comments name
    a block path too (they are not step code and must not be reported)."""
    gen = generate_ecu(ECU("sink_host", HOST_X86_64, [kitchen_sink]), tmp_path)
    locs = locate_blocks(gen.path, "sink", gen.positions["sink"])
    lines = (gen.path / "sink.c").read_text().splitlines()
    functions = _functions_by_pycparser(gen.path, "sink", HOST_X86_64, tmp_path)
    names = {name for _, name in functions}
    assert {"sink_step_10ms", "sink_step_30ms", "sink_init"} <= names and any(n.startswith("sink_lut_") for n in names)
    steps = [l for l in locs if l.kind in ("output", "update")]
    # every whole-line block comment of the step functions is found, nothing else
    expected = [i for i, line in enumerate(lines, start=1)
                if re.fullmatch(r"    /\* sink/[^ ]+( \(update\))? \*/", line)
                and _enclosing(functions, i).startswith("sink_step_")]
    assert [l.line for l in steps] == expected and len(steps) > 15
    for loc in locs[1:]:
        assert _enclosing(functions, loc.line) == loc.function
    assert {l.function for l in steps} == {"sink_step_10ms", "sink_step_30ms"}
    assert ("sink/slow", "sink_step_30ms") in {(l.block, l.function) for l in steps}
    assert not any(l.function.startswith("sink_lut_") for l in locs)
    blocks = {b.path for b in component_interface(kitchen_sink(), "fixed").program.blocks}
    assert {l.block for l in locs[1:]} <= blocks


def test_locate_functions_finds_each_definition_and_its_body(traced):
    lines = (traced.path / "cruise_ctrl.c").read_text().splitlines()
    spans = locate_functions(traced.path, "cruise_ctrl", traced.positions["cruise_ctrl"])
    assert [f.name for f in spans] == ["cruise_ctrl_init", "cruise_ctrl_step_10ms"]
    for f in spans:
        assert lines[f.line - 1].startswith(f"void {f.name}(")      # the signature's first line
        assert lines[f.body_start - 2] == "{" and lines[f.body_end - 1] == "}"
