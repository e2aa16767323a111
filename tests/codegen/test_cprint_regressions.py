"""Regressions of the C printer (``codegen.cprint``) found by independent testing, one named test
(or group) per defect, each compiled and compared with MIL-fixed (``mbd.pybackend``) step by step:

1. mixed fixed/float operations: operand expressions are precedence-safe (``a / b`` of a
   fixed-point ``b`` into a double divided by ``(double)b`` and then multiplied by ``2^-F``);
2. double -> fixed conversions are exact for every finite double, rounding and overflow mode and
   fraction length (the runtime side is ``test_runtime.py``'s d2q cases; here: components);
3. NaN -> boolean is 0 (R7, R11);
4. a closed loop with a lookup outside and one inside the component compiles (unique table names)
   and is bit-exact with MIL;
5. ``Lookup2D`` is printed, bit-exact for fixed and float types;
6. reading the simulation time is refused before printing, naming every block;
7. one signal on both inputs of MinMax / RelationalOperator / XOR prints no self-comparison
   (clang and gcc with -Wall -Wextra -Werror).

Expected values come from the Python backend, which runs ``mbd.fixpt`` (checked independently
against exact rational arithmetic and fxpmath), never from the C.
"""
from __future__ import annotations

import math
import shutil
import subprocess
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
import pytest

from codegen.package import generate_ecu
from codegen.profiles import HOST_X86_64
from mbd.compiler import component_interface
from mbd.diagram import Component
from mbd.errors import CodegenError
from mbd.pybackend import compile_component_step
from codegen.ecu import ECU

from test_generated import UBSAN, build_component

pytestmark = pytest.mark.sil

WARN = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Wsign-conversion", "-Wshadow",
        "-Wcast-qual", "-Wundef", "-Werror", "-DMBD_HOST_BUILD"]


def same_value(got: Any, want: Any) -> bool:
    """Bit-exact equality of stored values: integers equal; doubles equal with the same sign of
    zero, or both NaN."""
    if isinstance(want, float) or isinstance(got, float):
        g, w = float(got), float(want)
        if math.isnan(w):
            return math.isnan(g)
        return g == w and math.copysign(1.0, g) == math.copysign(1.0, w)
    return int(got) == int(want)


@dataclass
class Built:
    """A component generated into C, compiled with cffi, and its MIL-fixed reference."""

    ffi: Any
    lib: Any
    code: Any
    program: Any
    path: Path

    def compare(self, rows: Iterable[dict[str, Any]]) -> int:
        """Step C and MIL-fixed with each row of stored input values (by port name, every rate
        on every row: components here have one rate); assert every output and state equal;
        return the number of values compared."""
        code, program = self.code, self.program
        ref = compile_component_step(program)
        lib, ffi = self.lib, self.ffi
        ins = ffi.new(f"{code.name}_in_t *")
        outs = ffi.new(f"{code.name}_out_t *")
        state = ffi.new(f"{code.name}_state_t *")
        getattr(lib, f"{code.name}_init")(state)
        cal = ffi.new(f"{code.name}_cal_t *", getattr(lib, f"{code.name}_cal_default"))
        assert len(code.rates) == 1
        step = getattr(lib, f"{code.name}_step_{code.rates[0].suffix}")
        member = {f.model_name: f.name for f in code.inputs}
        out_member = {f.model_name: f.name for f in code.outputs}
        S = ref.init()
        compared = 0
        for k, row in enumerate(rows):
            for port, v in row.items():
                setattr(ins, member[port], v)
            step(state, cal, ins, outs)
            want = ref.step(0, S, dict(row))
            for port, value in want.items():
                got = getattr(outs, out_member[port])
                assert same_value(got, value), f"row {k} {row}: output {port}: C {got!r} vs MIL {value!r}"
                compared += 1
            got_states = [getattr(state, f.name) for f in code.states]
            assert all(same_value(g, w) for g, w in zip(got_states, S)), f"row {k}: states C {got_states} vs MIL {S}"
        return compared


def build(factory: Callable[[], Component], tmp_path: Path, flags: list[str] = UBSAN) -> Built:
    gen = generate_ecu(ECU("regress", HOST_X86_64, [factory]), tmp_path / "gen")
    code = gen.components[0]
    ffi, lib = build_component(gen.path, code, tmp_path, flags)
    return Built(ffi, lib, code, component_interface(factory(), "fixed").program, gen.path)


def compile_warning_free(factory: Callable[[], Component], tmp_path: Path) -> str:
    """The component's .c compiled with gcc and clang under -Wall -Wextra -Werror (and the
    strict flags of the other tests); returns the C source."""
    gen = generate_ecu(ECU("regress", HOST_X86_64, [factory]), tmp_path / "warn")
    c_file = gen.path / f"{gen.components[0].name}.c"
    compiled = 0
    for cc in ("gcc", "clang"):
        if shutil.which(cc) is None:
            continue
        r = subprocess.run([cc, *WARN, "-I", str(gen.path), "-c", str(c_file), "-o", str(tmp_path / f"{cc}.o")],
                           capture_output=True, text=True)
        assert r.returncode == 0 and not r.stderr.strip(), f"{cc}:\n{r.stderr}"
        compiled += 1
    assert compiled, "neither gcc nor clang is installed"
    return c_file.read_text()


def stored_rows(rng, types: dict[str, Any], n: int, extra: Iterable[dict[str, Any]] = ()) -> list[dict[str, Any]]:
    """Random stored values of each port's type (5 % at the ends of the range and 0), after the
    rows of ``extra``."""
    rows = list(extra)
    for _ in range(n):
        row = {}
        for port, t in types.items():
            if t.is_float:
                row[port] = float(rng.choice([rng.normal() * 100, rng.uniform(-1e6, 1e6), 0.0, -0.0, math.nan,
                                              math.inf, -math.inf, 1e308, 5e-324, 2.5, -2.5]))
            elif t.is_bool:
                row[port] = bool(rng.integers(0, 2))
            else:
                lo, hi = t.min_stored, t.max_stored
                row[port] = int(rng.choice([lo, hi, 0])) if rng.random() < 0.05 else int(rng.integers(lo, hi + 1))
        rows.append(row)
    return rows


def input_types(factory: Callable[[], Component]) -> dict[str, Any]:
    return {port: v.type for port, v, _ in component_interface(factory(), "fixed").program.inputs}


# ============================================================================ 1. precedence
def _shift_block():
    from mbd.blocks import Abs

    class Shift(Abs):
        """``y = u * 2**n`` converted to ``dtype``: the IR's ``shift`` op as a block (for tests)."""

        def __init__(self, n: int, **kw):
            super().__init__(**kw)
            self.n = n

        def output(self, b, u):
            return {"y": b.shift(u["u"], self.n, b.out_type("y"), self.rnd, self.ovf)}

    return Shift


_Shift = _shift_block()


def _mixed_ops() -> Component:
    """Every mixed fixed/float op kind with a fixed-point operand of a nonzero fraction length
    next to a double one, both orders where the op has two operands, double and fixed outputs
    (shift through a test block, since no library block emits the IR's shift op)."""
    from mbd.blocks import (Abs, DataTypeConversion, Divide, Gain, Lookup1D, MathFunction, MinMax,
                            Product, RelationalOperator, Sum, Switch)

    c = Component("mixed", 0.01)
    u = c.inport("u", "ufix16_En5")
    s = c.inport("s", "sfix16_En10")
    d = c.inport("d", "double")
    outs = []

    def out(block, name: str, dtype: str):
        y = c.outport(name, dtype)
        c.connect(block, y)
        outs.append(name)

    # the reported case: u / u with a double output (1.0 in MIL, 2^-10 in the former C)
    q = c.add(Divide(dtype="double"), "uu")
    c.connect(u, q.inp.u1)
    c.connect(u, q.inp.u2)
    out(q, "y_uu", "double")
    for name, (a, b) in {"us": (u, s), "su": (s, u), "du": (d, u), "ud": (u, d), "sd": (s, d), "ds": (d, s)}.items():
        for kind, blk in (("div", lambda: Divide(dtype="double")),
                          ("mul", lambda: Product("**", dtype="double")),
                          ("add", lambda: Sum("++", dtype="double")),
                          ("sub", lambda: Sum("+-", dtype="double")),
                          ("min", lambda: MinMax("min", 2, dtype="double")),
                          ("max", lambda: MinMax("max", 2, dtype="double"))):
            bl = c.add(blk(), f"{kind}_{name}")
            c.connect(a, bl.inp.u1)
            c.connect(b, bl.inp.u2)
            out(bl, f"y_{kind}_{name}", "double")
        cmp = c.add(RelationalOperator("<"), f"cmp_{name}")
        c.connect(a, cmp.inp.u1)
        c.connect(b, cmp.inp.u2)
        out(cmp, f"y_cmp_{name}", "boolean")
    # a double quotient of fixed operands into a fixed output (from_double of the whole quotient)
    qf = c.add(Divide(dtype="sfix32_En8", rnd="nearest"), "div_fixed_out")
    c.connect(d, qf.inp.u1)
    c.connect(s, qf.inp.u2)
    out(qf, "y_div_fixed_out", "sfix32_En8")
    for kind, blk in (("neg", lambda: Sum("-", dtype="double")), ("abs", lambda: Abs(dtype="double")),
                      ("conv", lambda: DataTypeConversion("double")), ("gain", lambda: Gain(-0.375, dtype="double")),
                      ("sqrt", lambda: MathFunction("sqrt")),
                      ("lut", lambda: Lookup1D([-1.0, 0.0, 3.0], [2.0, -1.0, 5.0], table_type="double",
                                               dtype="double"))):
        bl = c.add(blk(), f"{kind}_s")
        c.connect(s, bl)
        out(bl, f"y_{kind}_s", "double")
    # the IR's shift op (no library block emits it): a fixed value into a double, a double into
    # a fixed type, and doubles shifted so far that 2^n itself is not a double (C's ldexp gives
    # inf where a huge double overflows, and the correctly rounded subnormal or 0 below)
    for name, src, n, dtype in (("shift_s", s, -3, "double"), ("shift_d", d, -4, "sfix16_En4"),
                                ("shift_u", u, 7, "double"), ("shift_dl", d, 4, "double"),
                                ("shift_dL", d, 1100, "double"), ("shift_dR", d, -1100, "double")):
        bl = c.add(_Shift(n, dtype=dtype, rnd="nearest"), name)
        c.connect(src, bl)
        out(bl, f"y_{name}", dtype)
    # a select of a double and a fixed value (the switch converts its data inputs)
    sw = c.add(Switch(0.0, ">=", dtype="double"), "sw")
    c.connect(u, sw.inp.u1)
    c.connect(s, sw.inp.u2)
    c.connect(d, sw.inp.u3)
    out(sw, "y_sw", "double")
    return c


def test_double_quotient_of_one_fixed_signal_by_itself_is_one_in_c(tmp_path):
    """Defect 1, the reported case: ufix16_En5 u, Divide(dtype="double") of u/u gives 1.0 (not
    2^-10: ``a / (double)b * 2^-5``)."""
    def comp() -> Component:
        from mbd.blocks import Divide
        c = Component("uu", 0.01)
        u = c.inport("u", "ufix16_En5")
        q = c.add(Divide(dtype="double"), "q")
        c.connect(u, q.inp.u1)
        c.connect(u, q.inp.u2)
        c.connect(q, c.outport("y", "double"))
        return c

    b = build(comp, tmp_path)
    rows = [{"u": v} for v in (1, 2, 3, 32, 1000, 65535)]
    assert b.compare(rows) == len(rows)
    want = compile_component_step(b.program)
    assert want.step(0, want.init(), {"u": 3}) == {"y": 1.0}


def test_every_mixed_fixed_float_op_is_bit_exact_with_mil(tmp_path):
    """Defect 1, the class: add, sub, mul, div, min, max, cmp with fixed and double operands in
    both orders, neg, abs, convert, gain (mul by a constant), shift, a math call and a double
    lookup of a fixed input, a select of fixed and double data, a double quotient into a fixed
    output."""
    b = build(_mixed_ops, tmp_path)
    rng = np.random.default_rng(91)
    types = input_types(_mixed_ops)
    extra = [{"u": 1, "s": 1, "d": 0.5}, {"u": 65535, "s": -32768, "d": -0.0}, {"u": 0, "s": 0, "d": math.nan},
             {"u": 7, "s": -5, "d": 1e308}, {"u": 7, "s": 5, "d": -1.7976931348623157e308},
             {"u": 3, "s": 3, "d": 5e-324}, {"u": 3, "s": 3, "d": 3e-310}, {"u": 9, "s": 1, "d": math.inf}]
    assert b.compare(stored_rows(rng, types, 600, extra)) >= 600 * 50


# ============================================================================ 2. double -> fixed
MODES = ("floor", "ceiling", "zero", "nearest", "round", "convergent")
D2Q_TYPES = ("ufix12_En2", "sfix16_E4", "sfix8_En12", "ufix1", "sfix2_En1", "int32", "uint32", "sfix32_En40",
             "ufix32_E20", "sfix24_E992", "ufix16_En1070")
EXTREME_DOUBLES = (1e308, -1e308, 1.7976931348623157e308, -1.7976931348623157e308, 5e-324, -5e-324,
                   2.2250738585072014e-308, 3 * 5e-324, 2.0**63, -(2.0**63), math.nextafter(2.0**63, 0.0),
                   math.nextafter(2.0**63, math.inf), 2.5, -2.5, 0.5, -0.5, 0.0, -0.0, math.inf, -math.inf,
                   math.nan, 1234.5678, -1e-7, 2.0**-1072 * 5)


def _conversions() -> Component:
    from mbd.blocks import DataTypeConversion

    c = Component("d2q", 0.01)
    x = c.inport("x", "double")
    for t in D2Q_TYPES:
        for rnd in MODES:
            for ovf in ("saturate", "wrap"):
                blk = c.add(DataTypeConversion(t, rnd=rnd, ovf=ovf), f"{t}_{rnd}_{ovf}")
                c.connect(x, blk, c.outport(f"y_{t}_{rnd}_{ovf}", t))
    return c


def test_double_to_fixed_conversion_is_exact_for_extreme_doubles(tmp_path):
    """Defect 2: DataTypeConversion of a double into fixed-point types with negative, zero and
    beyond-the-word fraction lengths, all 6 roundings x 2 overflows, for +-DBL_MAX, subnormals,
    ties, values around 2^63, -0, inf and NaN; the two reported cases are checked by value too
    (against fixpt.quantize and the exact rational)."""
    b = build(_conversions, tmp_path)
    rows = [{"x": v} for v in EXTREME_DOUBLES]
    assert b.compare(rows) == len(rows) * len(D2Q_TYPES) * 12
    # the reported values, from the exact product (not from the C): 1e308 * 4 is an integer
    # multiple of 2^12, and 5e-324 * 2^-4 is a positive value below 1 (ceiling: 1)
    assert (Fraction(1e308) * 4) % 4096 == 0
    ref = compile_component_step(b.program)
    got = ref.step(0, ref.init(), {"x": 1e308})
    assert got["y_ufix12_En2_nearest_wrap"] == 0
    got = ref.step(0, ref.init(), {"x": 5e-324})
    assert got["y_sfix16_E4_ceiling_saturate"] == 1


# ============================================================================ 3. NaN -> boolean
def test_nan_converts_to_false_in_c(tmp_path):
    """Defect 3: NaN, 0 and -0 are false, every other double (also inf, subnormals) is true, in
    a conversion to boolean and in a double lookup with a boolean output type... (R7, R11)."""
    def comp() -> Component:
        from mbd.blocks import DataTypeConversion, Divide

        c = Component("nanbool", 0.01)
        x = c.inport("x", "double")
        s = c.inport("s", "sfix16_En4")
        conv = c.add(DataTypeConversion("boolean"), "conv")
        c.connect(x, conv, c.outport("b", "boolean"))
        # a double quotient into a boolean output: 0/0 is NaN -> false
        q = c.add(Divide(dtype="boolean"), "q")
        c.connect(x, q.inp.u1)
        c.connect(s, q.inp.u2)
        c.connect(q, c.outport("bq", "boolean"))
        return c

    b = build(comp, tmp_path)
    rows = [{"x": v, "s": s} for v in (math.nan, -math.nan, 0.0, -0.0, 5e-324, 1.0, -math.inf, math.inf)
            for s in (0, 1, -3)]
    ref = compile_component_step(b.program)
    assert ref.step(0, ref.init(), {"x": math.nan, "s": 1})["b"] == 0
    assert ref.step(0, ref.init(), {"x": 0.0, "s": 0})["bq"] == 0   # 0/0 = NaN
    assert b.compare(rows) == len(rows) * 2
    assert "mbd_d2b(" in (b.path / f"{b.code.name}.c").read_text()


# ============================================================================ 4. lookup names
def test_closed_loop_with_lookups_outside_and_inside_the_component_compiles_and_is_bit_exact(tmp_path):
    """Defect 4: a PiecewiseLinear source in the loop (a double lookup1d printed by the loop) and
    a Lookup1D inside the component, compiled into one translation unit as accelerated SIL does
    (the component's .c included after the loop), bit-exact with MIL-fixed."""
    import cffi

    from codegen.closedloop import print_closed_loop
    from codegen.cprint import print_component
    from mbd.blocks import Lookup1D, PiecewiseLinear, UnitDelay
    from mbd.diagram import Diagram
    from mbd.simulate import Simulator

    from support.cbuild import load_extension

    def controller() -> Component:
        c = Component("ctl", 0.01)
        u = c.inport("u", "sfix16_En8")
        lut = c.add(Lookup1D([-10.0, 0.0, 4.0, 10.0], [1.0, -2.0, 3.5, 0.25], table_type="sfix16_En10",
                             dtype="sfix16_En10", rnd="nearest"), "lut")
        z = c.add(UnitDelay(0.0, dtype="sfix16_En10"), "z")
        c.connect(u, lut, z, c.outport("y", "sfix16_En10"))
        return c

    model = Diagram("loop2")
    src = model.add(PiecewiseLinear([0.0, 0.5, 1.0, 2.0], [-12.0, 3.0, 9.0, -1.0], dtype="sfix16_En8",
                                    rnd="nearest", sample_time=0.01), "profile")
    ctl = model.add(controller(), "ctl")
    model.connect(src, ctl.inp.u)
    model.log(src, name="profile")
    model.log(ctl.out.y, name="y")
    sim = Simulator(model, mode="fixed", dt=0.01)
    ref = sim.run(2.0)
    comp_path = ctl.path
    code = print_component(component_interface(ctl).program, comp_path=comp_path, name="ctl")
    assert code.tables and code.tables[0].startswith("static int16_t ctl_lut_1(")
    loop = print_closed_loop(sim.program, "sil", components={comp_path: code})
    assert "sil_lut_1(" in loop
    gen = generate_ecu(ECU("regress", HOST_X86_64, [controller]), tmp_path / "gen")
    (tmp_path / "mbd_target.h").write_text(
        "#ifndef MBD_TARGET_H\n#define MBD_TARGET_H\n#define MBD_ARITHMETIC_SHIFT 1\n#define MBD_USE_FLOAT 1\n#endif\n")
    unit = (f'#include "{(tmp_path / "mbd_target.h").as_posix()}"\n' + loop
            + f'#include "{(gen.path / "ctl.c").as_posix()}"\n')
    ffi = cffi.FFI()
    ffi.cdef("int64_t sil_run(int64_t n_ticks, double *log, double *final_states);")
    ffi, lib = load_extension(ffi, "sil2", tmp_path, unit, include_dirs=[str(tmp_path), str(gen.path)],
                              extra_compile_args=["-std=c99", "-O2", "-fno-wrapv", "-ffp-contract=off", "-UNDEBUG",
                                                  "-DMBD_HOST_BUILD", *UBSAN],
                              extra_link_args=UBSAN, libraries=["m"])
    n = sim.n_ticks(2.0)
    signals = sim.program.signals
    log = ffi.new("double[]", len(signals) * (n + 1))
    final = ffi.new("double[]", len(sim.program.states))
    lib.sil_run(n, log, final)
    got = np.frombuffer(ffi.buffer(log), dtype=np.float64).reshape(len(signals), n + 1)
    assert len(signals) >= 2
    for i, sig in enumerate(signals):
        np.testing.assert_array_equal(got[i], ref.stored[sig.name].astype(np.float64), err_msg=sig.name)


def test_closed_loop_refuses_a_component_with_its_own_c_name():
    """Two programs printed with the same prefix would define the same table functions."""
    from codegen.closedloop import print_closed_loop
    from codegen.cprint import print_component
    from models import cruise_control as cc
    from mbd.simulate import Simulator

    sc = cc.SCENARIOS["hill_6deg"]
    model = sc.build()
    sim = Simulator(model, mode="fixed", dt=sc.dt)
    comp = model.find("cruise_ctrl")
    code = print_component(component_interface(comp).program, comp_path=comp.path, name="loop")
    with pytest.raises(CodegenError, match="same C name"):
        print_closed_loop(sim.program, "loop", components={comp.path: code})


# ============================================================================ 5. Lookup2D
def _lookup2d_component(seed: int, floating: bool = False) -> Callable[[], Component]:
    """Random 2-D tables over random types, one Lookup2D per rounding mode, on two inputs whose
    ranges pass both ends of the breakpoints (so clamping is exercised)."""
    from mbd.blocks import Lookup2D

    rng = np.random.default_rng(seed)
    nx, ny = int(rng.integers(2, 6)), int(rng.integers(2, 5))
    bpx = sorted(set(float(v) for v in np.round(rng.uniform(-100, 100, nx) * 4) / 4))
    bpy = sorted(set(float(v) for v in np.round(rng.uniform(0, 50, ny) * 8) / 8))
    while len(bpx) < 2:
        bpx.append(bpx[-1] + 1.5)
    while len(bpy) < 2:
        bpy.append(bpy[-1] + 0.625)
    table = [[float(v) for v in np.round(rng.uniform(-60, 60, len(bpy)) * 16) / 16] for _ in bpx]

    def comp() -> Component:
        c = Component(f"lut2_{seed}{'_f' if floating else ''}", 0.01)
        x = c.inport("x", "double" if floating else "sfix16_En6")
        y = c.inport("y", "ufix12_En4")
        for rnd in MODES:
            kw = dict(bpx_type="sfix16_En2", bpy_type="ufix16_En3", table_type="sfix16_En4", dtype="sfix16_En7")
            if floating:
                kw = dict(bpx_type="double", bpy_type="ufix16_En3", table_type="sfix16_En4", dtype="sfix16_En7")
            lut = c.add(Lookup2D(bpx, bpy, table, rnd=rnd, **kw), f"lut_{rnd}")
            c.connect(x, lut.inp.u1)
            c.connect(y, lut.inp.u2)
            c.connect(lut, c.outport(f"z_{rnd}", "sfix16_En7"))
        # coarser output than the table (k < 0) and a wider one (k > 0), and a double output
        for name, dtype, tt in (("coarse", "sfix8_En1", "sfix16_En4"), ("fine", "sfix32_En16", "sfix16_En4"),
                                ("dbl", "double", "sfix16_En4")):
            lut = c.add(Lookup2D(bpx, bpy, table, bpx_type="sfix16_En2", bpy_type="ufix16_En3", table_type=tt,
                                 dtype=dtype, rnd="convergent"), f"lut_{name}")
            c.connect(x, lut.inp.u1)
            c.connect(y, lut.inp.u2)
            c.connect(lut, c.outport(f"z_{name}", dtype))
        return c

    comp.breakpoints = (bpx, bpy)  # type: ignore[attr-defined]
    return comp


def _lookup2d_rows(comp, rng, n: int) -> list[dict[str, Any]]:
    """Random inputs plus every breakpoint, the midpoints between breakpoints (ties for the
    exact interpolation) and values beyond both ends, as stored values of the input types."""
    bpx, bpy = comp.breakpoints
    types = input_types(comp)
    from mbd import fixpt

    def stored(v: float, t) -> Any:
        return float(v) if t.is_float else fixpt.quantize(v, t, "nearest", "saturate")

    xs = list(bpx) + [(a + b) / 2 for a, b in zip(bpx, bpx[1:])] + [bpx[0] - 7.0, bpx[-1] + 7.0, -1e4, 1e4]
    ys = list(bpy) + [(a + b) / 2 for a, b in zip(bpy, bpy[1:])] + [0.0, bpy[-1] + 3.0, 255.0]
    rows = [{"x": stored(a, types["x"]), "y": stored(b, types["y"])} for a in xs for b in ys]
    return rows + stored_rows(rng, types, n)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_lookup2d_fixed_point_is_bit_exact_with_mil(tmp_path, seed):
    """Defect 5: Lookup2D printed as C, fixed point (R14: exact, rounded once with each mode,
    saturated, both inputs clamped), against MIL-fixed, including ends, ties and clamping."""
    comp = _lookup2d_component(seed)
    b = build(comp, tmp_path)
    n = b.compare(_lookup2d_rows(comp, np.random.default_rng(seed), 1500))
    assert n >= 1500 * 9


@pytest.mark.parametrize("seed", [4, 5])
def test_lookup2d_float_variants_are_bit_exact_with_mil(tmp_path, seed):
    """Defect 5: a double input or breakpoint type makes the lookup a double evaluation (along x
    at columns j and j+1, then along y), into fixed and double outputs; NaN gives 0 / NaN."""
    comp = _lookup2d_component(seed, floating=True)
    b = build(comp, tmp_path)
    rows = _lookup2d_rows(comp, np.random.default_rng(seed), 1500) + [{"x": math.nan, "y": 3}]
    assert b.compare(rows) >= 1500 * 9


def _fine_input_over_coarse_breakpoints() -> Component:
    """An input finer than its breakpoints (sfix32_En10 against sfix32_E0 breakpoints at 2^21 - 1
    and 2^21): the common grid reaches 2^31 while the segment and the table stay small, so the
    working type is int32_t and the grid's int64_t values must be subtracted before narrowing."""
    from mbd.blocks import Lookup1D, Lookup2D

    c = Component("finegrid", 0.01)
    x = c.inport("x", "sfix32_En10")
    y = c.inport("y", "sfix8_En0")
    l2 = c.add(Lookup2D([2.0**21 - 1, 2.0**21], [0.0, 1.0], [[1.0, 2.0], [3.0, 4.0]], bpx_type="sfix32_E0",
                        bpy_type="sfix8_En0", table_type="sfix8_En0", dtype="sfix8_En0", rnd="nearest"), "l2")
    c.connect(x, l2.inp.u1)
    c.connect(y, l2.inp.u2)
    c.connect(l2, c.outport("z2", "sfix8_En0"))
    l1 = c.add(Lookup1D([2.0**21 - 1, 2.0**21], [1.0, 3.0], bp_type="sfix32_E0", table_type="sfix8_En0",
                        dtype="sfix8_En0", rnd="nearest"), "l1")
    c.connect(x, l1, c.outport("z1", "sfix8_En0"))
    return c


def test_lookup_with_an_input_finer_than_its_breakpoints_has_no_signed_overflow(tmp_path):
    """Found by review: ``(int32_t)bx[1] - (int32_t)bx[0]`` narrowed 2^31 before subtracting
    (UBSan: signed integer overflow at x = INT32_MAX). Built with UBSan, against MIL-fixed, at
    both ends, inside the segment and clamped on both sides; MIL's value at the top is the
    table's end (R14 clamps), checked by value too."""
    b = build(_fine_input_over_coarse_breakpoints, tmp_path)
    lo = (2**21 - 1) << 10                     # the first breakpoint; the second, 2^31, is beyond the input
    xs = [2**31 - 1, -(2**31), 0, lo, lo + 1, lo + 512, lo + 1023, lo - 1]
    rows = [{"x": x, "y": y} for x in xs for y in (-128, 0, 1, 2, 127)]
    assert b.compare(rows) == len(rows) * 2
    step = compile_component_step(b.program)
    # at x = 2^21 - 2^-10 (one LSB below the second breakpoint) the exact values are
    # 1 + 2 (1 - 2^-10) and 1 + 2 (1 - 2^-10) at y = 0: both round to nearest 3
    assert step.step(0, step.init(), {"x": 2**31 - 1, "y": 0}) == {"z1": 3, "z2": 3}


def test_lookup2d_too_wide_for_64_bits_names_the_block():
    """A table whose exact numerator needs more than 64 bits is refused, naming the block."""
    from codegen.cprint import print_component
    from mbd.blocks import Lookup2D

    c = Component("wide2", 0.01)
    x = c.inport("x", "sfix32_En0")
    y = c.inport("y", "sfix32_En0")
    lut = c.add(Lookup2D([-2.0e9, 2.0e9], [-2.0e9, 2.0e9], [[-2.0e9, 2.0e9], [2.0e9, -2.0e9]],
                         bpx_type="sfix32_En0", bpy_type="sfix32_En0", table_type="sfix32_En0",
                         dtype="sfix32_En0"), "huge")
    c.connect(x, lut.inp.u1)
    c.connect(y, lut.inp.u2)
    c.connect(lut, c.outport("z", "sfix32_En0"))
    with pytest.raises(CodegenError, match=r"wide2/huge.*more than 64"):
        print_component(component_interface(c).program)


# ============================================================================ 6. simulation time
def test_reading_the_simulation_time_is_refused_before_printing_naming_every_block():
    """Defect 6: a component with time sources is refused by print_component with one message
    that names every offending block and says what to use instead."""
    from codegen.cprint import print_component
    from mbd.blocks import Ramp, Step, Sum

    c = Component("timed", 0.01)
    st = c.add(Step(0.5, 0.0, 1.0, dtype="sfix16_En8"), "step")
    rp = c.add(Ramp(2.0, dtype="sfix16_En8"), "ramp")
    s = c.add(Sum("++", dtype="sfix16_En8"), "sum")
    c.connect(st, s.inp.u1)
    c.connect(rp, s.inp.u2)
    c.connect(s, c.outport("y", "sfix16_En8"))
    with pytest.raises(CodegenError) as e:
        print_component(component_interface(c).program)
    msg = str(e.value)
    assert msg.startswith("timed/ramp, timed/step: a component cannot read the simulation time in C")
    assert "UnitDelay" in msg and "Sum" in msg and "inport" in msg


# ============================================================================ 7. self-comparisons
def _same_signal() -> Component:
    from mbd.blocks import DataTypeConversion, LogicalOperator, MinMax, RelationalOperator

    c = Component("selfcmp", 0.01)
    u = c.inport("u", "sfix16_En5")
    b = c.inport("b", "boolean")
    d = c.inport("d", "double")
    for kind in ("min", "max"):
        for src, name, dtype in ((u, "u", "sfix8_En2"), (d, "d", "double"), (d, "dq", "sfix16_En3"),
                                 (u, "ud", "double")):
            m = c.add(MinMax(kind, 2, dtype=dtype, rnd="nearest"), f"{kind}_{name}")
            c.connect(src, m.inp.u1)
            c.connect(src, m.inp.u2)
            c.connect(m, c.outport(f"y_{kind}_{name}", dtype))
    for i, op in enumerate(("==", "!=", "<", "<=", ">", ">=")):
        for src, name in ((u, "u"), (b, "b"), (d, "d")):
            r = c.add(RelationalOperator(op), f"rel{i}_{name}")
            c.connect(src, r.inp.u1)
            c.connect(src, r.inp.u2)
            c.connect(r, c.outport(f"r{i}_{name}", "boolean"))
    for op in ("XOR", "AND", "OR"):
        lg = c.add(LogicalOperator(op, 2), f"logic_{op}")
        c.connect(b, lg.inp.u1)
        c.connect(b, lg.inp.u2)
        c.connect(lg, c.outport(f"l_{op}", "boolean"))
    bu = c.add(DataTypeConversion("boolean"), "bu")
    c.connect(u, bu, c.outport("y_bu", "boolean"))
    return c


def test_one_signal_on_both_inputs_compiles_warning_free_and_bit_exact(tmp_path):
    """Defect 7: MinMax, RelationalOperator and XOR/AND/OR of one signal with itself print no
    self-comparison (clang's and gcc's -Wtautological-compare under -Wall -Wextra -Werror), and
    compute what MIL computes: a double x <= x is false for NaN, so it becomes the NaN test x == x
    (x < x and x > x are false)."""
    src = compile_warning_free(_same_signal, tmp_path)
    for bad in ("in->u <= in->u", "in->u >= in->u", "in->b != in->b", "in->d < in->d", "in->d >= in->d"):
        assert bad not in src, bad
    assert "in->d == in->d" in src and "in->d != in->d" in src
    b = build(_same_signal, tmp_path)
    rows = stored_rows(np.random.default_rng(7), input_types(_same_signal), 400,
                       [{"u": -32768, "b": True, "d": math.nan}, {"u": 32767, "b": False, "d": -0.0}])
    assert b.compare(rows) >= 400 * 20


# ============================================================================ all of the above
def test_the_new_prints_build_warning_free_and_cppcheck_clean(tmp_path):
    """Lookup2D (fixed and float), the exact double -> fixed conversions and the folded
    self-comparisons, printed for the host and for Cortex-M4, compile warning-free under the
    strict flags with gcc, clang and arm-none-eabi-gcc, and cppcheck reports nothing. (The
    mixed-op component is left out: its u / u of a double is printed as a division of an
    expression by itself, which cppcheck calls a duplicate expression.)"""
    from codegen.profiles import PROFILES

    factories = [_lookup2d_component(1), _lookup2d_component(4, floating=True), _conversions, _same_signal]
    compilers = {"host_x86_64": [("gcc", ["-DMBD_HOST_BUILD"]), ("clang", ["-DMBD_HOST_BUILD"])],
                 "cortex_m4": [("arm-none-eabi-gcc", ["-mcpu=cortex-m4", "-mthumb"])]}
    compiled = 0
    for prof, ccs in compilers.items():
        profile = PROFILES[prof]
        gen = generate_ecu(ECU("regress", profile, factories), tmp_path / prof)
        for c_file in sorted(gen.path.glob("*.c")):
            if c_file.name == "main.c":
                continue
            for cc, flags in ccs:
                if shutil.which(cc) is None:
                    continue
                r = subprocess.run([cc, *WARN[:-1], *flags, "-I", str(gen.path), "-c", str(c_file),
                                    "-o", str(tmp_path / "x.o")], capture_output=True, text=True)
                assert r.returncode == 0 and not r.stderr.strip(), f"{cc} {prof} {c_file.name}:\n{r.stderr}"
                compiled += 1
        if shutil.which("cppcheck") is None:
            continue
        r = subprocess.run(["cppcheck", "--enable=warning,style,portability", "--std=c99", "--error-exitcode=1",
                            "--inline-suppr", "--quiet", "-I", str(gen.path), "-DMBD_HOST_BUILD", "-DCHAR_BIT=8",
                            f"-DSHRT_MAX={profile.shrt_max}", f"-DINT_MAX={profile.int_max}",
                            f"-DLONG_MAX={profile.long_max}L", "-DINT64_MAX=9223372036854775807", str(gen.path)],
                           capture_output=True, text=True)
        assert r.returncode == 0 and not r.stderr.strip(), r.stdout + r.stderr
    assert compiled >= 4
