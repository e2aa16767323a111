"""Code for a profile without int64_t (``has_int64=False``): the runtime's 32-bit-only wide helpers
and the components printed through them.

* The ``mbd_wide`` helpers of ``codegen/runtime/mbd_fixpt.h`` (compiled with ``MBD_HAS_INT64 0``,
  ``-fsanitize=undefined -fno-sanitize-recover=all -fno-wrapv``, run as a host program reading
  cases on stdin) against Python integers: ``mbd.fixpt.shift_round`` / ``div_round`` for the six
  rounding modes, and plain ``+ - *``, comparison, clamping and ``mod 2^w`` for the rest, on edge
  values (0, +-1, INT32_MIN/MAX, UINT32_MAX, +-2^32, +-2^62, the limits of each precondition,
  rounding ties) and random cases.
* Components printed for ``has_int64=False`` are bit-exact against MIL-fixed on the host
  (``difftest.fuzz`` with its ``host_narrow`` profile, UBSan builds): the cruise controller,
  hand-made components whose every op needs a wide intermediate, and random fixed-point
  components.
* The generated C has no 64-bit type, the preprocessed runtime has none either, and the code
  builds with ``avr-gcc -mmcu=atmega2560 -std=c99 -Os`` (skipped when avr-gcc is missing).
"""
from __future__ import annotations

import random
import re
import shutil
import subprocess
from collections import Counter
from pathlib import Path

import pytest

from codegen.cprint import print_component
from codegen.ecu import ECU, ECUComponent
from codegen.package import generate_ecu
from codegen.profiles import AVR8_NARROW, HOST_X86_64
from difftest import fuzz
from mbd import fixpt as fx
from mbd.compiler import component_interface
from mbd.errors import CodegenError
from mbd.types import fixdt
from models.cruise_control import cruise_controller
from support.tools import require

RUNTIME = Path(__file__).resolve().parents[2] / "codegen" / "runtime"
MODES = fx.ROUNDING_MODES
I64_MIN, I64_MAX = -(1 << 63), (1 << 63) - 1
SIXTY_FOUR = re.compile(r"int64|uint64|long\s+long")

# ----------------------------------------------------------------------------- the helpers
DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#define MBD_ARITHMETIC_SHIFT %(arith)d
#define MBD_HAS_INT64 0
#include "mbd_fixpt.h"

static mbd_wide rd(void)
{
    unsigned long h, l;
    if (scanf("%%lx %%lx", &h, &l) != 2) {
        exit(2);
    }
    return mbd_wide_make((uint32_t)h, (uint32_t)l);
}

static unsigned rdu(void)
{
    unsigned v;
    if (scanf("%%u", &v) != 1) {
        exit(2);
    }
    return v;
}

static void pr(mbd_wide r)
{
    printf("%%08lx %%08lx\n", (unsigned long)r.hi, (unsigned long)r.lo);
}

int main(void)
{
    char op[32];
    while (scanf("%%31s", op) == 1) {
        mbd_wide a, b, c;
        if (!strcmp(op, "add")) { a = rd(); b = rd(); pr(mbd_wide_add(a, b)); }
        else if (!strcmp(op, "sub")) { a = rd(); b = rd(); pr(mbd_wide_sub(a, b)); }
        else if (!strcmp(op, "mul")) { a = rd(); b = rd(); pr(mbd_wide_mul(a, b)); }
        else if (!strcmp(op, "neg")) { a = rd(); pr(mbd_wide_neg(a)); }
        else if (!strcmp(op, "shl")) { a = rd(); pr(mbd_wide_shl(a, rdu())); }
        else if (!strcmp(op, "cmp")) { a = rd(); b = rd(); printf("%%d\n", mbd_wide_cmp(a, b)); }
        else if (!strcmp(op, "sat")) { a = rd(); b = rd(); c = rd(); pr(mbd_sat_w(a, b, c)); }
        else if (!strcmp(op, "to_i32")) { a = rd(); printf("%%ld\n", (long)mbd_wide_to_i32(a)); }
        else if (!strcmp(op, "lo")) { a = rd(); printf("%%lu\n", (unsigned long)mbd_wide_lo(a)); }
        else if (!strcmp(op, "of_i32")) { long v; if (scanf("%%ld", &v) != 1) return 2; pr(mbd_wide_of_i32((int32_t)v)); }
        else if (!strcmp(op, "of_u32")) { unsigned long v; if (scanf("%%lu", &v) != 1) return 2; pr(mbd_wide_of_u32((uint32_t)v)); }
        else if (!strcmp(op, "wrap_s")) { a = rd(); printf("%%ld\n", (long)mbd_wrap_s_w(a, rdu())); }
        else if (!strcmp(op, "wrap_u")) { a = rd(); printf("%%lu\n", (unsigned long)mbd_wrap_u_w(a, rdu())); }
%(modes)s
        else { return 3; }
    }
    return 0;
}
"""
_MODE_LINES = "\n".join(
    f'        else if (!strcmp(op, "shr_{m}")) {{ a = rd(); pr(mbd_shr_{m}_w(a, rdu())); }}\n'
    f'        else if (!strcmp(op, "div_{m}")) {{ a = rd(); b = rd(); pr(mbd_div_{m}_w(a, b)); }}'
    for m in MODES)


def _words(v: int) -> str:
    u = v % (1 << 64)
    return f"{u >> 32:x} {u & 0xFFFFFFFF:x}"


def _unwords(line: str) -> int:
    hi, lo = (int(p, 16) for p in line.split())
    u = (hi << 32) | lo
    return u - (1 << 64) if u >> 63 else u


@pytest.fixture(scope="module", params=[1, 0], ids=["arith_shift", "logical_shift"])
def driver(request, tmp_path_factory):
    """The driver program, built with UBSan (aborting on the first report) and -fno-wrapv."""
    require("gcc")
    cc = shutil.which("gcc")
    d = tmp_path_factory.mktemp(f"wide{request.param}")
    src = d / "driver.c"
    src.write_text(DRIVER % {"arith": request.param, "modes": _MODE_LINES})
    exe = d / "driver"
    subprocess.run([cc, "-std=c99", "-O1", "-Wall", "-Wextra", "-Werror", "-fno-wrapv", "-fsanitize=undefined",
                    "-fno-sanitize-recover=all", "-I", str(RUNTIME), str(src), "-o", str(exe)], check=True)

    def run(lines: list[str]) -> list[str]:
        p = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True)
        assert p.returncode == 0 and not p.stderr, p.stderr[-2000:]
        out = p.stdout.splitlines()
        assert len(out) == len(lines)
        return out
    return run


EDGE = sorted({0, 1, -1, 2, -2, 3, -3, 2**31 - 1, -(2**31), 2**31, -(2**31) - 1, 2**32 - 1, 2**32, -(2**32),
               2**32 + 1, 2**16, -(2**16), 2**48 - 1, 2**62, -(2**62), 2**62 - 1, I64_MAX, I64_MIN + 1, I64_MIN})


def _rand64(r: random.Random, bits: int | None = None) -> int:
    b = r.randint(1, 63) if bits is None else bits
    return r.randint(-(1 << b), (1 << b) - 1)


@pytest.mark.sil  # compiles the runtime header
def test_ring_operations_match_python_integers(driver):
    """add, sub, mul (modulo 2^64, which is the exact result when it is in range), neg, shl, the
    comparison and the conversions, on every pair of edge values and 20 000 random pairs."""
    r = random.Random(20261217)
    pairs = [(a, b) for a in EDGE for b in EDGE]
    pairs += [(_rand64(r), _rand64(r)) for _ in range(20000)]
    pairs += [(_rand64(r, 31), _rand64(r, 31)) for _ in range(5000)]   # 32 x 32 -> 64 products
    lines, want = [], []
    for a, b in pairs:
        for op, v in (("add", a + b), ("sub", a - b), ("mul", a * b)):
            lines.append(f"{op} {_words(a)} {_words(b)}")
            want.append(("w", (v + (1 << 63)) % (1 << 64) - (1 << 63)))
        lines.append(f"cmp {_words(a)} {_words(b)}")
        want.append(("i", (a > b) - (a < b)))
    for a in EDGE + [_rand64(r) for _ in range(3000)]:
        lines.append(f"neg {_words(a)}")
        want.append(("w", (-a + (1 << 63)) % (1 << 64) - (1 << 63)))
        k = r.randint(0, 63)
        lines.append(f"shl {_words(a)} {k}")
        want.append(("w", ((a << k) + (1 << 63)) % (1 << 64) - (1 << 63)))
        if -(2**31) <= a < 2**31:
            lines += [f"to_i32 {_words(a)}", f"of_i32 {a}"]
            want += [("i", a), ("w", a)]
        if 0 <= a < 2**32:
            lines += [f"lo {_words(a)}", f"of_u32 {a}"]
            want += [("i", a), ("w", a)]
    got = driver(lines)
    bad = [(ln, g, w) for ln, g, (kind, w) in zip(lines, got, want)
           if (_unwords(g) if kind == "w" else int(g)) != w]
    assert not bad, bad[:10]
    assert len(lines) > 100_000


def _shift_cases(r: random.Random) -> list[tuple[int, int]]:
    """(x, s) with 1 <= s <= 62 and |x| + 2^s <= INT64_MAX (mbd_shr_*_i64's precondition)."""
    cases = []
    for s in (1, 2, 3, 15, 16, 17, 30, 31, 32, 33, 47, 48, 61, 62):
        lim = I64_MAX - (1 << s)
        for x in EDGE:
            if abs(x) <= lim:
                cases.append((x, s))
        for k in range(-3, 4):   # ties and their neighbours: (2k+1) * 2^(s-1) +- 1
            t = (2 * k + 1) << (s - 1)
            cases += [(t + e, s) for e in (-1, 0, 1) if abs(t + e) <= lim]
        cases += [(lim, s), (-lim, s)]
    for _ in range(30000):
        s = r.randint(1, 62)
        lim = I64_MAX - (1 << s)
        x = _rand64(r)
        if r.random() < 0.3:
            x = (r.randint(-(1 << 20), 1 << 20) * 2 + 1) << (s - 1)   # a tie
        if abs(x) <= lim:
            cases.append((x, s))
    return cases


@pytest.mark.sil  # compiles the runtime header
def test_rounding_shifts_match_fixpt(driver):
    """mbd_shr_<mode>_w(x, s) == fixpt.shift_round(x, s, mode) for every mode."""
    cases = _shift_cases(random.Random(7))
    lines = [f"shr_{m} {_words(x)} {s}" for x, s in cases for m in MODES]
    got = driver(lines)
    want = [fx.shift_round(x, s, m) for x, s in cases for m in MODES]
    bad = [(ln, _unwords(g), w) for ln, g, w in zip(lines, got, want) if _unwords(g) != w]
    assert not bad, bad[:10]
    ties = sum(1 for x, s in cases if x % (1 << s) == 1 << (s - 1))
    assert ties > 1000


@pytest.mark.sil  # compiles the runtime header
def test_rounding_divisions_match_fixpt(driver):
    """mbd_div_<mode>_w(n, d) == fixpt.div_round(n, d, mode): d != 0, n and d not -2^63 (the
    precondition of mbd_div_*_i64); edge pairs, exact ties, both word-size paths of the division."""
    r = random.Random(11)
    vals = [v for v in EDGE if v != I64_MIN]
    cases = [(n, d) for n in vals for d in vals if d != 0]
    for _ in range(20000):
        d = _rand64(r, r.choice((3, 16, 31, 32, 40, 62)))
        n = _rand64(r)
        if r.random() < 0.2:                       # ties: n = (2q+1) * d / 2 with d even
            d = 2 * (d // 2) or 2
            n = (2 * r.randint(-(1 << 20), 1 << 20) + 1) * (d // 2)
        if d != 0 and abs(n) < 2**63 and abs(d) < 2**63:
            cases.append((n, d))
    lines = [f"div_{m} {_words(n)} {_words(d)}" for n, d in cases for m in MODES]
    got = driver(lines)
    want = [fx.div_round(n, d, m) for n, d in cases for m in MODES]
    bad = [(ln, _unwords(g), w) for ln, g, w in zip(lines, got, want) if _unwords(g) != w]
    assert not bad, bad[:10]


@pytest.mark.sil  # compiles the runtime header
def test_saturation_and_wrap_match_python(driver):
    """mbd_sat_w clamps; mbd_wrap_s_w / mbd_wrap_u_w are fixpt.wrap into a w-bit type."""
    r = random.Random(3)
    xs = EDGE + [_rand64(r) for _ in range(5000)]
    lines, want = [], []
    for x in xs:
        lo, hi = sorted((_rand64(r), _rand64(r)))
        lines.append(f"sat {_words(x)} {_words(lo)} {_words(hi)}")
        want.append(("w", min(max(x, lo), hi)))
        for w in (2, 8, 16, 17, 31, 32, r.randint(2, 32)):
            lines.append(f"wrap_s {_words(x)} {w}")
            want.append(("i", fx.wrap(x, fixdt(True, w, 0))))
        for w in (1, 8, 16, 31, 32, r.randint(1, 32)):
            lines.append(f"wrap_u {_words(x)} {w}")
            want.append(("i", fx.wrap(x, fixdt(False, w, 0))))
    got = driver(lines)
    bad = [(ln, g, w) for ln, g, (kind, w) in zip(lines, got, want)
           if (_unwords(g) if kind == "w" else int(g)) != w]
    assert not bad, bad[:10]


@pytest.mark.sil  # compiles the runtime header
def test_no_64_bit_type_in_the_preprocessed_runtime():
    """With MBD_HAS_INT64 0 nothing of mbd_fixpt.h that is compiled names a 64-bit type (the
    header's <stdint.h> is left out: its own typedefs are the C library's)."""
    require("gcc")
    cc = shutil.which("gcc")
    text = (RUNTIME / "mbd_fixpt.h").read_text().replace("#include <stdint.h>", "")
    out = subprocess.run([cc, "-E", "-P", "-std=c99", "-DMBD_HAS_INT64=0", "-DMBD_ARITHMETIC_SHIFT=1", "-"],
                         input=text, capture_output=True, text=True, check=True).stdout
    assert "mbd_wide_mul" in out and "mbd_shr_floor_i32" in out
    assert not SIXTY_FOUR.search(out), SIXTY_FOUR.search(out)
    # and with int64 the wide helpers are not compiled
    out64 = subprocess.run([cc, "-E", "-P", "-std=c99", "-DMBD_ARITHMETIC_SHIFT=1", "-"],
                           input=text, capture_output=True, text=True, check=True).stdout
    assert "mbd_wide" not in out64 and "mbd_shr_floor_i64" in out64


@pytest.mark.sil  # compiles the runtime header
def test_float_needs_int64():
    """MBD_USE_FLOAT with MBD_HAS_INT64 0 stops the build: the double helpers compute in int64_t."""
    require("gcc")
    cc = shutil.which("gcc")
    p = subprocess.run([cc, "-fsyntax-only", "-std=c99", "-DMBD_HAS_INT64=0", "-DMBD_USE_FLOAT=1",
                        "-DMBD_ARITHMETIC_SHIFT=1", "-I", str(RUNTIME), "-x", "c", "-"],
                       input='#include "mbd_fixpt.h"\n', capture_output=True, text=True)
    assert p.returncode != 0 and "MBD_HAS_INT64" in p.stderr


# ----------------------------------------------------------------------------- components
def _spec(name: str, inports: list[tuple[str, str]], blocks: list[dict], outs: list[tuple[str, str, str]]) -> dict:
    return {"name": name, "period": 0.01, "inports": [{"name": n, "type": t} for n, t in inports],
            "blocks": blocks, "outports": [{"name": n, "type": t, "src": s} for n, t, s in outs]}


def _wide_specs() -> list[dict]:
    """Components each of whose ops needs an intermediate beyond 32 bits: products of two
    32-bit signals, sums with large alignment shifts, divisions of a scaled 32-bit numerator,
    min/max and comparisons across distant binary points, negation and absolute value of the
    most negative value, saturating and wrapping outputs, in every rounding mode."""
    specs = []
    for i, rnd in enumerate(MODES):
        for ovf in ("saturate", "wrap"):
            j = f"{i}{ovf[0]}"
            specs.append(_spec(f"wmul{j}", [("a", "sfix32_En8"), ("b", "sfix32_En20")], [
                {"kind": "Product", "name": "p", "in": ["a", "b"],
                 "args": {"ops": "**", "dtype": "sfix32_En10", "rnd": rnd, "ovf": ovf}},
                {"kind": "Product", "name": "q", "in": ["a", "b"],
                 "args": {"ops": "**", "dtype": "ufix32_En0", "rnd": rnd, "ovf": ovf}},
                {"kind": "Sum", "name": "s", "in": ["a", "b"],
                 "args": {"signs": "+-", "dtype": "sfix32_En16", "rnd": rnd, "ovf": ovf}},
                {"kind": "Product", "name": "d", "in": ["a", "b"],
                 "args": {"ops": "*/", "dtype": "sfix32_En4", "rnd": rnd, "ovf": ovf}},
                {"kind": "MinMax", "name": "m", "in": ["a", "b"],
                 "args": {"kind": "min" if i % 2 else "max", "n": 2, "dtype": "sfix16_En4", "rnd": rnd, "ovf": ovf}},
                {"kind": "Abs", "name": "ab", "in": ["a"], "args": {"dtype": "sfix32_En8", "rnd": rnd, "ovf": ovf}},
                {"kind": "RelationalOperator", "name": "c", "in": ["a", "b"], "args": {"op": "<="}},
            ], [("y1", "sfix32_En10", "p"), ("y2", "ufix32_En0", "q"), ("y3", "sfix32_En16", "s"),
                ("y4", "sfix32_En4", "d"), ("y5", "sfix16_En4", "m"), ("y6", "sfix32_En8", "ab"),
                ("y7", "boolean", "c")]))
            specs.append(_spec(f"wu{j}", [("a", "ufix32_En3"), ("b", "sfix32_E2")], [
                {"kind": "Product", "name": "p", "in": ["a", "b"],
                 "args": {"ops": "**", "dtype": "sfix32_E30", "rnd": rnd, "ovf": ovf}},
                {"kind": "Sum", "name": "s", "in": ["a", "b", "a"],
                 "args": {"signs": "+-+", "dtype": "ufix32_En1", "rnd": rnd, "ovf": ovf}},
                {"kind": "Product", "name": "d", "in": ["b", "a"],
                 "args": {"ops": "*/", "dtype": "sfix32_En2", "rnd": rnd, "ovf": ovf}},
            ], [("y1", "sfix32_E30", "p"), ("y2", "ufix32_En1", "s"), ("y3", "sfix32_En2", "d")]))
    # a wide product and a wide gain read as booleans (nonzero)
    specs.append(_spec("wbool", [("a", "sfix32_En8"), ("b", "sfix32_En20")], [
        {"kind": "Product", "name": "p", "in": ["a", "b"],
         "args": {"ops": "**", "dtype": "boolean", "rnd": "floor", "ovf": "saturate"}},
        {"kind": "Gain", "name": "g", "in": ["a"], "args": {"k": 3.0e5, "dtype": "boolean", "rnd": "floor", "ovf": "wrap"}},
    ], [("y", "boolean", "p"), ("z", "boolean", "g")]))
    # 1-D lookups whose exact interpolation needs more than 32 bits (table values or output
    # fractions far from the input's), one per rounding mode; signed and unsigned outputs
    cases = [("floor", "sfix32_En16", "sfix32_En20"), ("nearest", "sfix32_En4", "ufix32_En0"),
             ("convergent", "sfix16_En0", "sfix32_En10"), ("zero", "ufix32_En8", "sfix16_En4"),
             ("round", "sfix32_En8", "sfix32_En8"), ("ceiling", "sfix32_En16", "sfix32_En18")]
    for i, (rnd, tt, dt) in enumerate(cases):
        table = [0.0, 3.0, 100.0, 7.0, 30000.0] if tt.startswith("u") else [-20000.0, 3.0, 100.0, -7.0, 30000.0]
        specs.append(_spec(f"wlut{i}", [("a", "sfix32_En8")], [
            {"kind": "Lookup1D", "name": "t", "in": ["a"],
             "args": {"breakpoints": [-1000.0, -3.5, 0.0, 7.25, 5000.0], "table": table, "bp_type": None,
                      "table_type": tt, "dtype": dt, "rnd": rnd}}], [("y", dt, "t")]))
    return specs


def _uses_wide(code) -> bool:
    return any(h.startswith("mbd_wide_") or h.endswith("_w") for h in code.helpers)


def _narrow_code(spec: dict):
    comp = fuzz.build_component(spec)
    program = component_interface(comp).program
    return print_component(program, fuzz._fuzz_profile("host_narrow"), comp_path=comp.path)


@pytest.mark.sil
def test_cruise_controller_is_bit_exact_without_int64():
    comp = cruise_controller()
    code = print_component(component_interface(comp).program, AVR8_NARROW, comp_path=comp.path)
    assert _uses_wide(code)   # its PI sums and products do need more than 32 bits
    res = fuzz.check_component(comp, steps=1000, rng=5, profile="host_narrow")
    assert res.ok, res.describe()


@pytest.mark.sil
def test_wide_components_are_bit_exact_without_int64():
    """Every op of these components goes through the wide helpers, bit-exact with MIL-fixed."""
    specs = _wide_specs()
    for spec in specs:
        code = _narrow_code(spec)
        assert _uses_wide(code), spec["name"]
        wide_ops = {h for h in code.helpers if h.endswith("_w") or h.startswith("mbd_wide_")}
        assert {"mbd_wide_mul", "mbd_wide_add"} & wide_ops, spec["name"]
    assert "mbd_wide_cmp" in _narrow_code(next(s for s in specs if s["name"] == "wbool")).helpers
    results = fuzz.check_specs(specs, steps=400, seed=17, batch_size=12, processes=1, profile="host_narrow")
    bad = [r.describe() for r in results if not r.ok]
    assert not bad, bad[:3]
    assert len(results) == len(specs) == 31


#: what a has_int64=False profile still refuses, and only this
_REFUSALS = ("computes in floating point, and the target profile has no int64_t",
             "lookup2d's exact interpolation needs an intermediate of more than 32 bits, and the target profile "
             "has no int64_t",
             "lookup1d's exact interpolation needs an intermediate of more than 32 bits, and the target profile "
             "has no int64_t")


@pytest.mark.sil
def test_random_fixed_point_components_are_bit_exact_without_int64(monkeypatch):
    """60 random fixed-point components (fuzz's generator without floating point) printed for a
    profile without int64_t, against MIL-fixed; those the printer refuses are refused only for
    the documented reasons."""
    monkeypatch.setattr(fuzz, "FEATURES", fuzz.FEATURES - {"float"})
    r = random.Random(20261217)
    specs, refused, wide = [], Counter(), 0
    while len(specs) < 60:
        spec = fuzz.random_valid_spec(r, max_blocks=10, name=f"nw{len(specs)}")
        try:
            code = _narrow_code(spec)
        except CodegenError as e:
            assert any(m in str(e) for m in _REFUSALS), str(e)
            refused[next(m for m in _REFUSALS if m in str(e))[:20]] += 1
            continue
        wide += _uses_wide(code)
        specs.append(spec)
    results = fuzz.check_specs(specs, steps=300, seed=3, batch_size=20, processes=1, profile="host_narrow")
    bad = [res.describe() for res in results if not res.ok]
    assert not bad, bad[:3]
    assert wide >= 30, (wide, refused)   # 44 of the 60 of this seed need a wide intermediate


# ----------------------------------------------------------------------------- the files
def _generate(tmp_path: Path, profile, specs: list[dict]) -> Path:
    comps = [ECUComponent(cruise_controller)]
    for spec in specs:
        comps.append(ECUComponent(lambda s=spec: fuzz.build_component(s)))
    return generate_ecu(ECU("narrow", profile, tuple(comps)), tmp_path).path


def test_generated_files_have_no_64_bit_type(tmp_path):
    folder = _generate(tmp_path, AVR8_NARROW, _wide_specs()[:4])
    texts = {p.name: p.read_text() for p in folder.iterdir() if p.suffix in (".c", ".h") and p.name != "mbd_fixpt.h"}
    assert "cruise_ctrl.c" in texts and "mbd_target.h" in texts
    assert "#define MBD_HAS_INT64 0" in texts["mbd_target.h"]
    assert any("mbd_wide_mul(" in t for t in texts.values())
    hits = {n: SIXTY_FOUR.findall(t) for n, t in texts.items() if SIXTY_FOUR.search(t)}
    assert not hits, hits


def test_floating_point_is_refused_naming_the_block():
    spec = _spec("fl", [("a", "double")], [
        {"kind": "Gain", "name": "g", "in": ["a"], "args": {"k": 2.0, "dtype": "sfix16_En4"}}],
        [("y", "sfix16_En4", "g")])
    with pytest.raises(CodegenError, match=r"fl/g: .*floating point.*has_int64=False"):
        _narrow_code(spec)
    # the same component prints for a profile with int64
    comp = fuzz.build_component(spec)
    print_component(component_interface(comp).program, HOST_X86_64, comp_path=comp.path)


@pytest.mark.sil
def test_builds_with_avr_gcc(tmp_path):
    require("avr-gcc")
    folder = _generate(tmp_path, AVR8_NARROW, _wide_specs())
    sources = sorted(p for p in folder.iterdir() if p.suffix == ".c")
    assert len(sources) >= 3
    for src in sources:
        p = subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-std=c99", "-Os", "-Wall", "-Wextra", "-Wconversion",
                            "-Wsign-conversion", "-Werror", "-c", str(src), "-o", str(tmp_path / (src.stem + ".o"))],
                           capture_output=True, text=True)
        assert p.returncode == 0, (src.name, p.stderr[-3000:])
