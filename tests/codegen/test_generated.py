"""The correctness rules of the generated C (issue: the autocoder), each enforced here:

* bit-exact with MIL-fixed: every component, compiled with UBSan, stepped with random inputs,
  every output and every state compared with the Python backend, step by step;
* no undefined behaviour: the same runs under -fsanitize=undefined with no recovery;
* no floating point in fixed-point components (``codegen.inspect.find_floating_point``: pycparser on
  the preprocessed source);
* cppcheck reports nothing on the generated folder.
"""
from __future__ import annotations

import re
import subprocess
from pathlib import Path

import cffi
import numpy as np
import pytest

from codegen.ccode import ComponentCode
from codegen.inspect import find_floating_point, preprocess
from codegen.package import generate_ecu
from codegen.profiles import HOST_X86_64
from mbd.blocks import (Abs, DataTypeConversion, DiscreteIntegrator, Divide, Gain, Lookup1D, MinMax,
                        Product, RateLimiter, RateTransition, Relay, Saturation, Sum, Switch, UnitDelay)
from mbd.compiler import component_interface
from mbd.diagram import Component
from mbd.pybackend import compile_component_step
from codegen.ecu import ECU
from models.ecus import ECUS

from support.cbuild import load_extension
from support.tools import require

ROOT = Path(__file__).resolve().parents[2]
GENERATED = ROOT / "generated_c"
STEPS = 10_000
UBSAN = ["-fsanitize=undefined", "-fno-sanitize-recover=undefined"]


def kitchen_sink() -> Component:
    """A component that exercises what the PI does not: products and quotients, wrap and every
    rounding mode, min/max, abs, a fixed-point lookup, relays, rate limiting, a backward-Euler
    integrator with limits, a negative gain, and a second, slower rate behind a rate transition."""
    c = Component("sink", 0.01)
    a = c.inport("a", "sfix16_En8")
    b = c.inport("b", "sfix16_En4")
    n = c.inport("n", "int8")
    y1, y2, y3, y4, y5 = (c.outport(f"y{i}", t) for i, t in
                          enumerate(["sfix16_En8", "sfix32_En12", "int8", "ufix8_En4", "sfix16_En10"], 1))
    prod = c.add(Product("**", dtype="sfix32_En12", rnd="nearest"), "prod")
    quot = c.add(Divide(dtype="sfix16_En8", rnd="convergent", ovf="wrap"), "quot")
    mx = c.add(MinMax("max", 2, dtype="sfix16_En8", rnd="round"), "mx")
    ab = c.add(Abs(dtype="sfix16_En8"), "abs")
    lut = c.add(Lookup1D([-100.0, -10.0, 0.0, 5.0, 100.0], [3.0, -2.5, 0.0, 7.75, 1.0],
                         table_type="sfix16_En10", dtype="sfix16_En10", rnd="zero"), "lut")
    wrap8 = c.add(DataTypeConversion("int8", rnd="ceiling", ovf="wrap"), "wrap8")
    neg = c.add(Gain(-1.75, dtype="sfix16_En8"), "neg")
    s = c.add(Sum("+-+", dtype="sfix16_En8", acc_type="sfix32_En16"), "sum")
    relay = c.add(Relay(on_point=1.0, off_point=-1.0, on_value=2.0, off_value=-3.0, dtype="sfix16_En8"), "relay")
    lim = c.add(RateLimiter(rising=50.0, falling=-20.0, dtype="sfix16_En8"), "lim")
    integ = c.add(DiscreteIntegrator(gain=2.0, method="backward", lower=-50.0, upper=50.0, dtype="sfix32_En12"),
                  "integ")
    sw = c.add(Switch(0.0, ">=", dtype="sfix16_En8"), "sw")
    rt = c.add(RateTransition(sample_time=0.03), "rt")
    slow = c.add(UnitDelay(0.0, dtype="sfix16_En8", sample_time=0.03), "slow")
    slow_gain = c.add(Gain(0.3, dtype="sfix16_En8", sample_time=0.03), "slow_gain")
    back = c.add(RateTransition(sample_time=0.01), "back")
    ufix = c.add(DataTypeConversion("ufix8_En4", rnd="floor", ovf="saturate"), "ufix")
    sat = c.add(Saturation(-4.0, 4.0, dtype="sfix16_En10"), "sat")
    c.connect(a, prod.inp.u1)
    c.connect(b, prod.inp.u2)
    c.connect(a, quot.inp.u1)
    c.connect(b, quot.inp.u2)
    c.connect(quot, mx.inp.u1)
    c.connect(a, mx.inp.u2)
    c.connect(mx, ab)
    c.connect(ab, s.inp.u1)
    c.connect(neg, s.inp.u2)
    c.connect(b, neg)
    c.connect(relay, s.inp.u3)
    c.connect(a, relay)
    c.connect(s, lim)
    c.connect(lim, sw.inp.u1)
    c.connect(n, sw.inp.u2)
    c.connect(quot, sw.inp.u3)
    c.connect(sw, y1)
    c.connect(prod, integ)
    c.connect(integ, y2)
    c.connect(a, wrap8)
    c.connect(wrap8, y3)
    c.connect(sw, rt, slow_gain, slow, back, ufix, y4)
    c.connect(a, lut, sat, y5)
    # review regressions: an unsigned table output of 32 bits, |u| of an unsigned value, an
    # unsigned quotient, a two-point table, a block whose name is a step parameter's, a name that
    # is a <stdint.h> macro, and a conversion that floors away 40 fraction bits
    u = c.inport("u", "uint8")
    y6, y7, y8, y9 = (c.outport(f"y{i}", t) for i, t in enumerate(["uint32", "uint8", "uint8", "int16"], 6))
    lut32 = c.add(Lookup1D([0.0, 255.0], [0.0, 200.0], table_type="uint8", dtype="uint32"), "lut32")
    absu = c.add(Abs(dtype="uint8"), "in")
    divu = c.add(Divide(dtype="uint8", rnd="nearest"), "INT_FAST8_MAX")
    wide = c.add(DataTypeConversion("sfix32_En31"), "wide")
    narrow = c.add(DataTypeConversion("int16"), "narrow")
    c.connect(u, lut32, y6)
    c.connect(u, absu, y7)
    c.connect(u, divu.inp.u1)
    c.connect(absu, divu.inp.u2)
    c.connect(divu, y8)
    c.connect(a, wide, narrow, y9)
    return c


def ecus_under_test():
    return {**{name: ecu for name, ecu in ECUS.items()},
            "sink_host": ECU("sink_host", HOST_X86_64, [kitchen_sink])}


def _cdef(header: str) -> str:
    """The declarations of a generated header, for cffi (comments and preprocessor lines removed)."""
    text = re.sub(r"/\*.*?\*/", "", header, flags=re.S)
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))


def build_component(folder: Path, code: ComponentCode, tmp: Path, flags: list[str]):
    """The component's .c compiled into a Python extension (cffi API mode)."""
    header = (folder / f"{code.name}.h").read_text()
    ffi = cffi.FFI()
    ffi.cdef(_cdef(header))
    return load_extension(ffi, code.name, tmp, f'#include "{code.name}.h"\n',
                          sources=[str(folder / f"{code.name}.c")], include_dirs=[str(folder)],
                          extra_compile_args=["-std=c99", "-O2", "-fno-wrapv", "-UNDEBUG", "-DMBD_HOST_BUILD", *flags],
                          extra_link_args=flags)


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """Every ECU generated into a temporary folder (the committed one is checked elsewhere)."""
    out = tmp_path_factory.mktemp("gen")
    return {name: (generate_ecu(ecu, out), ecu) for name, ecu in ecus_under_test().items()}


def _cases():
    return [(ecu, comp) for ecu, e in ecus_under_test().items() for comp in e.components]


@pytest.mark.parametrize("ecu_name, index", [(e, i) for e, ecu in ecus_under_test().items()
                                             for i in range(len(ecu.components))])
@pytest.mark.sil
def test_generated_component_is_bit_exact_with_mil_fixed_under_ubsan(generated, tmp_path, ecu_name, index, capfd):
    gen, ecu = generated[ecu_name]
    comp = ecu.components[index].build()
    code = gen.components[index]
    ffi, lib = build_component(gen.path, code, tmp_path, UBSAN)
    program = component_interface(comp, "fixed").program
    ref = compile_component_step(program)
    rng = np.random.default_rng(2026 + index)
    ins = ffi.new(f"{code.name}_in_t *")
    outs = ffi.new(f"{code.name}_out_t *")
    state = ffi.new(f"{code.name}_state_t *")
    getattr(lib, f"{code.name}_init")(state)
    cal = ffi.new(f"{code.name}_cal_t *", getattr(lib, f"{code.name}_cal_default"))  # a copy, as an ECU would tune
    steps = [getattr(lib, f"{code.name}_step_{r.suffix}") for r in code.rates]
    base = min(r.period for r in code.rates)
    ticks = [(round(r.period / base), round(r.offset / base)) for r in code.rates]
    S = ref.init()
    in_fields = [(f.name, f.model_name, v.type) for f, (_, v, _) in zip(code.inputs, program.inputs)]
    out_fields = {f.model_name: f.name for f in code.outputs}
    st_fields = [f.name for f in code.states]
    compared = 0
    for k in range(STEPS):
        values = {}
        for member, port, t in in_fields:
            lo, hi = t.min_stored, t.max_stored
            v = int(rng.choice([lo, hi, 0])) if rng.random() < 0.05 else int(rng.integers(lo, hi + 1))
            setattr(ins, member, v)
            values[port] = v
        for ri, (per, off) in enumerate(ticks):
            if k < off or (k - off) % per:
                continue
            steps[ri](state, cal, ins, outs)
            want = ref.step(ri, S, values)
            for port, value in want.items():
                got = getattr(outs, out_fields[port])
                assert got == value, f"step {k}, rate {code.rates[ri].suffix}: output {port}: C {got} vs MIL {value}"
                compared += 1
            got_states = [getattr(state, f) for f in st_fields]
            assert got_states == list(S), f"step {k}: states C {got_states} vs MIL {list(S)}"
            compared += len(st_fields)
    err = capfd.readouterr().err
    assert "runtime error" not in err, err
    assert compared >= STEPS


@pytest.mark.tools("gcc")
@pytest.mark.sil
def test_fixed_point_components_contain_no_floating_point(generated, tmp_path):
    checked = 0
    for name, (gen, ecu) in generated.items():
        for code in gen.components:
            if code.uses_float:
                continue
            found = find_floating_point(gen.path / f"{code.name}.c", gen.path, ecu.profile)
            assert not found, f"{name}/{code.name}.c uses floating point: {found[:5]}"
            checked += 1
    assert checked >= 2
    # the check itself sees floating point where there is some
    probe = tmp_path / "probe.c"
    probe.write_text("double f(void) { return 1.5; }\n")
    assert find_floating_point(probe, tmp_path, HOST_X86_64) == ["probe.c:1: type double", "probe.c:1: literal 1.5"]


@pytest.mark.tools("cppcheck")
@pytest.mark.parametrize("which", ["committed adas", "generated"])
def test_cppcheck_reports_nothing_on_the_generated_code(generated, which):
    folders = [(GENERATED / "adas", ECUS["adas"].profile)] if which == "committed adas" else \
        [(gen.path, ecu.profile) for gen, ecu in generated.values()]
    for folder, profile in folders:
        r = subprocess.run(["cppcheck", "--enable=warning,style,portability", "--std=c99", "--error-exitcode=1",
                            "--inline-suppr", "--quiet", "-I", str(folder), "-DMBD_HOST_BUILD", "-DCHAR_BIT=8",
                            f"-DSHRT_MAX={profile.shrt_max}", f"-DINT_MAX={profile.int_max}",
                            f"-DLONG_MAX={profile.long_max}L", "-DINT64_MAX=9223372036854775807", str(folder)],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stdout + r.stderr
        assert r.stderr.strip() == "", r.stderr


STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Wsign-conversion", "-Wshadow",
          "-Wcast-qual", "-Wundef", "-Werror"]


@pytest.mark.parametrize("compiler, flags, profile_name", [
    ("gcc", ["-DMBD_HOST_BUILD"], "host_x86_64"),
    ("clang", ["-DMBD_HOST_BUILD"], "host_x86_64"),
    ("arm-none-eabi-gcc", ["-mcpu=cortex-m4", "-mthumb"], "cortex_m4"),
    ("avr-gcc", ["-mmcu=atmega2560"], "ecm16"),
])
@pytest.mark.sil
def test_the_real_printer_output_builds_warning_free(tmp_path, compiler, flags, profile_name):
    """The cruise controller and the kitchen sink, printed for the compiler's own profile."""
    require(compiler)
    from codegen.profiles import PROFILES
    profile = PROFILES[profile_name]
    ecu = ECU("strict", profile, [ECUS["adas"].components[0].source, kitchen_sink])
    gen = generate_ecu(ecu, tmp_path)
    for c_file in sorted(gen.path.glob("*.c")):
        if c_file.name == "main.c":
            continue
        r = subprocess.run([compiler, *STRICT, *flags, "-I", str(gen.path), "-c", str(c_file),
                            "-o", str(tmp_path / (c_file.stem + ".o"))], capture_output=True, text=True)
        assert r.returncode == 0, f"{compiler} {c_file.name}:\n{r.stderr}"


@pytest.mark.tools("gcc")
@pytest.mark.sil
def test_no_arithmetic_depends_on_the_width_of_int(generated, tmp_path):
    """On ECM16, int is 16 bits: an addition of two int16_t would be computed in int and could
    overflow there. Every +, -, * of a step function must therefore have operands cast to a
    fixed-width type (or be an unsigned loop index or a constant), which is what makes the code
    correct on both profiles whatever int is."""
    from pycparser import c_ast, c_parser

    fixed_width = {"int32_t", "int64_t", "uint32_t", "uint64_t", "double", "float"}

    class Arithmetic(c_ast.NodeVisitor):
        def __init__(self):
            self.bad: list[str] = []
            self.checked = 0
            self.declared: dict[str, str] = {}

        def visit_Decl(self, node):
            t = node.type
            if isinstance(t, c_ast.TypeDecl) and isinstance(t.type, c_ast.IdentifierType):
                self.declared[node.name] = " ".join(t.type.names)
            self.generic_visit(node)

        def visit_FuncDef(self, node):
            if node.decl.name.startswith(("mbd_shr_", "mbd_div_", "mbd_sat_", "mbd_wrap_", "mbd_d2q_")):
                return  # the runtime helpers: int32_t/int64_t parameters, tested on their own
            self.generic_visit(node)

        def ok(self, operand) -> bool:
            if isinstance(operand, c_ast.Cast):
                return " ".join(operand.to_type.type.type.names) in fixed_width
            if isinstance(operand, c_ast.Constant):
                return True
            if isinstance(operand, c_ast.ID):
                # a fixed-width local, or a small unsigned loop counter
                return self.declared.get(operand.name) in fixed_width or operand.name in ("i", "j", "k")
            if isinstance(operand, c_ast.BinaryOp) and operand.op in ("+", "-", "*"):
                return self.ok(operand.left) and self.ok(operand.right)
            if isinstance(operand, c_ast.FuncCall):
                return True                                  # helpers return int32_t/int64_t
            if isinstance(operand, c_ast.ArrayRef):
                return True                                  # tables are int32_t/int64_t/double
            return False

        def visit_BinaryOp(self, node):
            if node.op in ("+", "-", "*", "/", "%"):
                self.checked += 1
                if not (self.ok(node.left) and self.ok(node.right)):
                    self.bad.append(f"{node.coord}: {node.op}")
            self.generic_visit(node)

    total = 0
    for name, (gen, ecu) in generated.items():
        for code in gen.components:
            pre = preprocess(gen.path / f"{code.name}.c", gen.path, ecu.profile, tmp_path)
            v = Arithmetic()
            v.visit(c_parser.CParser().parse(pre, filename=f"{code.name}.c"))
            assert not v.bad, f"{name}/{code.name}.c: arithmetic in int: {v.bad[:5]}"
            total += v.checked
    assert total > 20
