"""The C fixed-point runtime ``codegen/runtime/mbd_fixpt.h`` against ``mbd.fixpt``, bit for bit.

The header is built with cffi (API mode) into two Python extensions, one per shift model of the
target profile: ``MBD_ARITHMETIC_SHIFT=1`` (floor is ``x >> s``) and ``=0`` (the portable formula).
Both are compiled with ``-std=c99 -O2 -fno-wrapv`` (Python's own CFLAGS carry ``-fwrapv``, which
would make signed overflow defined and hide it) and, where the compiler supports it, with
``-fsanitize=undefined,float-cast-overflow``: every C call runs with file descriptor 2 captured and
fails on a UBSan report (``test_ubsan_is_active`` proves that reports are caught).

The extensions export array wrappers (``t_<helper>(inputs..., out, n)``, plain functions that
cffi can call) around each ``static inline`` helper, so a whole batch costs one call. For each
helper and rounding mode the results must equal ``mbd.fixpt`` (``shift_round``, ``div_round``,
``saturate``, ``wrap``, ``quantize``) on

* exhaustive small ranges (e.g. every x in [-2^10, 2^10] for every s in 1..12),
* edge values at the limits of each helper's documented precondition (and ties next to them),
* ``N_RANDOM`` = 200 000 random cases per helper family and width (each evaluated in all six
  modes where the helper has modes), drawn from ``numpy.random.default_rng(11)`` (a fresh
  generator per family, so the cases do not depend on which tests run),

with zero mismatches. The reference values are computed once and compared with both builds.

Further checks: the header declares exactly the documented functions with the documented
signatures, each preceded by its comment; it includes only <stdint.h> (and <math.h> inside
``#if MBD_USE_FLOAT``); it compiles warning-free with gcc, clang, arm-none-eabi-gcc (Cortex-M4) and
avr-gcc (16-bit int, 32-bit double, so ``MBD_USE_FLOAT=0``) under the strict flags below; avr-gcc
refuses ``MBD_USE_FLOAT=1``; cppcheck reports nothing. A compiler or cppcheck that is not installed
skips its test.
"""
from __future__ import annotations

import importlib.util
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from mbd import fixpt as fx
from mbd.types import fixdt
from support.tools import require

RUNTIME_DIR = Path(__file__).resolve().parents[2] / "codegen" / "runtime"
HEADER = RUNTIME_DIR / "mbd_fixpt.h"

MODES = fx.ROUNDING_MODES
SEED = 11
N_RANDOM = 200_000

STRICT_FLAGS = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Wsign-conversion",
                "-Wshadow", "-Wcast-qual", "-Wundef", "-Werror"]
CPPCHECK_FLAGS = ["--enable=warning,style,portability", "--std=c99", "--error-exitcode=1",
                  "--inline-suppr", "-q"]
I64_MIN, I64_MAX = -(2**63), 2**63 - 1
I32_MIN, I32_MAX = -(2**31), 2**31 - 1

# ----------------------------------------------------------------------------- the API
# name -> (return type, ((param type, param name), ...)): exactly what the header must declare.
API: dict[str, tuple[str, tuple[tuple[str, str], ...]]] = {}
for _w in (32, 64):
    _t = f"int{_w}_t"
    for _m in MODES:
        API[f"mbd_shr_{_m}_i{_w}"] = (_t, ((_t, "x"), ("unsigned", "s")))
        API[f"mbd_div_{_m}_i{_w}"] = (_t, ((_t, "n"), (_t, "d")))
    API[f"mbd_sat_i{_w}"] = (_t, ((_t, "x"), (_t, "lo"), (_t, "hi")))
API["mbd_wrap_s_i64"] = ("int64_t", (("int64_t", "x"), ("unsigned", "w")))
API["mbd_wrap_u_i64"] = ("int64_t", (("int64_t", "x"), ("unsigned", "w")))
API["mbd_d2b"] = ("int", (("double", "v"),))
API["mbd_d2q_mant"] = ("int64_t", (("double", "x"),))
API["mbd_d2q_exp"] = ("int", (("double", "x"),))
API["mbd_d2q_lsat"] = ("int64_t", (("int64_t", "m"), ("unsigned", "k"), ("int64_t", "lo"), ("int64_t", "hi")))
API["mbd_d2q_lwrap"] = ("int64_t", (("int64_t", "m"), ("unsigned", "k"), ("unsigned", "w"), ("int", "is_signed")))
API["mbd_d2q_inf"] = ("int64_t", (("double", "x"), ("unsigned", "w"), ("int", "is_signed")))
for _m in MODES:
    API[f"mbd_d2q_{_m}"] = ("int64_t", (("double", "x"), ("int", "f"), ("int64_t", "lo"), ("int64_t", "hi")))
    API[f"mbd_d2q_wrap_{_m}"] = ("int64_t", (("double", "x"), ("int", "f"), ("unsigned", "w"),
                                             ("int", "is_signed")))
FLOAT_API = {name for name in API if name.startswith(("mbd_d2q_", "mbd_d2b"))}

_SIG_RE = re.compile(r"^static inline (\w+) (\w+)\(([^)]*)\)$", re.MULTILINE)


def header_signatures(text: str) -> dict[str, tuple[str, tuple[tuple[str, str], ...]]]:
    sigs = {}
    for ret, name, params in _SIG_RE.findall(text):
        sigs[name] = (ret, tuple(tuple(p.split()) for p in params.split(",")))  # type: ignore[misc]
    return sigs


# ----------------------------------------------------------------------------- C sources
def target_header(arith: int, use_float: int) -> str:
    return (f"/* mbd_target.h for the runtime tests */\n"
            f"#define MBD_ARITHMETIC_SHIFT {arith}\n#define MBD_USE_FLOAT {use_float}\n")


def wrapper_decls() -> list[tuple[str, str]]:
    """(prototype, body) of one array wrapper ``t_<helper>`` per helper (``t_`` + name without
    ``mbd_``): ``void t_x(const T1 *a0, ..., R *out, size_t n)``."""
    out = []
    for name, (ret, params) in API.items():
        args = ", ".join(f"const {t} *a{i}" for i, (t, _) in enumerate(params))
        proto = f"void t_{name[4:]}({args}, {ret} *out, size_t n)"
        call = ", ".join(f"a{i}[i]" for i in range(len(params)))
        body = f"{{ size_t i; for (i = 0; i < n; i++) out[i] = {name}({call}); }}"
        out.append((proto, body))
    return out


UB_PROBE = "int t_ub_probe(int x)"


def cffi_source() -> str:
    lines = ['#include "mbd_target.h"', '#include "mbd_fixpt.h"', ""]
    lines += [f"{proto}\n{body}" for proto, body in wrapper_decls()]
    # A deliberate signed overflow for INT_MAX, called only by test_ubsan_is_active.
    lines.append(f"{UB_PROBE} {{ return x + 1; }}")
    return "\n".join(lines) + "\n"


def cffi_cdef() -> str:
    return "\n".join(f"{proto};" for proto, _ in wrapper_decls()) + f"\n{UB_PROBE};\n"


def use_all_source() -> str:
    """A translation unit that calls every helper with run-time (volatile) arguments."""
    names = {"int64_t": {"x": "x64", "n": "x64", "d": "d64", "lo": "lo64", "hi": "hi64"},
             "int32_t": {"x": "x32", "n": "x32", "d": "d32", "lo": "lo32", "hi": "hi32"},
             "unsigned": {"s": "sh", "w": "wb", "k": "sh"}, "double": {"v": "dv", "x": "dv"},
             "int": {"is_signed": "sg", "f": "fl"}}
    names["int64_t"]["m"] = "m64"
    lines = ['#include "mbd_target.h"', '#include "mbd_fixpt.h"', "",
             "volatile int64_t x64 = -12345, d64 = 7, lo64 = -128, hi64 = 127, sink64;",
             "volatile int32_t x32 = -12345, d32 = 7, lo32 = -128, hi32 = 127, sink32;",
             "volatile unsigned sh = 3u, wb = 8u;", "volatile int sg = 1, fl = 4, sinkint;",
             "volatile int64_t m64 = INT64_C(4503599627370497);",
             "#if MBD_USE_FLOAT", "volatile double dv = -2.5;", "#endif", "",
             "int main(void)", "{"]
    for name, (ret, params) in API.items():
        args = ", ".join(names[t][p] for t, p in params)
        call = f"    sink{'int' if ret == 'int' else ret[3:5]} = {name}({args});"
        if name in FLOAT_API:
            call = f"#if MBD_USE_FLOAT\n{call}\n#endif"
        lines.append(call)
    lines += ["    return 0;", "}"]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- cffi builds
@contextmanager
def stderr_fd_captured():
    """Capture what C code writes to file descriptor 2 (UBSan reports) into a string."""
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(tmp.fileno(), 2)
        out: list[str] = []
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode(errors="replace"))


@dataclass
class Runtime:
    ffi: object
    lib: object
    arith: int
    sanitized: bool

    def call(self, helper: str, *args: np.ndarray) -> np.ndarray:
        """Run the array wrapper of ``helper`` over equally long input arrays; fail on any UBSan
        report."""
        ret, params = API[helper]
        n = len(args[0])
        bufs = []
        for (t, _), a in zip(params, args):
            dtype = {"int32_t": np.int32, "int64_t": np.int64, "unsigned": np.uintc,
                     "double": np.float64, "int": np.intc}[t]
            arr = np.ascontiguousarray(a, dtype=dtype)
            assert len(arr) == n
            bufs.append(self.ffi.from_buffer(f"{t}[]", arr))
        out = np.empty(n, dtype={"int32_t": np.int32, "int": np.intc}.get(ret, np.int64))
        with stderr_fd_captured() as err:
            getattr(self.lib, f"t_{helper[4:]}")(*bufs, self.ffi.from_buffer(f"{ret}[]", out), n)
        assert "runtime error" not in err[0], f"UBSan in {helper}:\n{err[0][:4000]}"
        return out.astype(np.int64)


def _build(root: Path, arith: int, sanitize: bool) -> tuple[object, object]:
    from cffi import FFI

    d = root / f"arith{arith}{'_ubsan' if sanitize else ''}"
    d.mkdir()
    (d / "mbd_target.h").write_text(target_header(arith, 1))
    modname = f"_mbd_fixpt_rt_a{arith}{'_ubsan' if sanitize else ''}"
    ffi = FFI()
    ffi.cdef(cffi_cdef())
    cflags = ["-std=c99", "-O2", "-fno-wrapv", "-UNDEBUG"]
    ldflags: list[str] = []
    if sanitize:
        cflags += ["-fsanitize=undefined,float-cast-overflow"]
        ldflags += ["-fsanitize=undefined,float-cast-overflow"]
    ffi.set_source(modname, cffi_source(), include_dirs=[str(d), str(RUNTIME_DIR)],
                   extra_compile_args=cflags, extra_link_args=ldflags, libraries=["m"])
    so = ffi.compile(tmpdir=str(d), verbose=False)
    spec = importlib.util.spec_from_file_location(modname, so)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.ffi, mod.lib


@pytest.fixture(scope="session")
def runtimes(tmp_path_factory) -> dict[int, Runtime]:
    from cffi.ffiplatform import VerificationError

    root = tmp_path_factory.mktemp("mbd_fixpt_runtime")
    libs: dict[int, Runtime] = {}
    for arith in (1, 0):
        try:
            ffi, lib = _build(root, arith, sanitize=True)
            libs[arith] = Runtime(ffi, lib, arith, True)
        except VerificationError:  # no UBSan runtime: the bit-exactness checks still run
            ffi, lib = _build(root, arith, sanitize=False)
            libs[arith] = Runtime(ffi, lib, arith, False)
    return libs


@pytest.fixture(params=[1, 0], ids=["arith_shift", "portable_shift"])
def rt(request, runtimes) -> Runtime:
    return runtimes[request.param]


@pytest.fixture(scope="session")
def cases():
    """``cases(make, *args)``: the cases of a generator (``cases(shift_cases, 32)``), made once per
    session and shared by every test (and both builds) that checks them; the generators are
    deterministic (a fresh rng per family), so sharing changes no case."""
    made: dict[tuple, Cases] = {}

    def get(make, *args) -> Cases:
        key = (make.__name__, *args)
        if key not in made:
            made[key] = make(*args)
        return made[key]

    return get


def assert_same(got: np.ndarray, want: np.ndarray, what: str, **inputs: np.ndarray) -> None:
    bad = np.flatnonzero(got != want)
    if bad.size:
        rows = []
        for i in bad[:12]:
            args = ", ".join(f"{k}={v[i]!r}" for k, v in inputs.items())
            rows.append(f"  {what}({args}) = {got[i]}, mbd.fixpt: {want[i]}")
        pytest.fail(f"{bad.size} of {len(got)} mismatches:\n" + "\n".join(rows))


# ----------------------------------------------------------------------------- case generators
def _signed_loguniform(rng, n: int, width: int) -> np.ndarray:
    """|x| with a uniformly drawn bit length 0..width-1 and a random sign (never the minimum)."""
    top = 2 ** (width - 1) - 1
    mag = rng.integers(0, top, size=n, endpoint=True, dtype=np.int64)
    mag >>= rng.integers(0, width - 1, size=n, endpoint=True)
    return np.where(rng.integers(0, 2, size=n) == 1, mag, -mag)


@dataclass
class Cases:
    inputs: dict[str, np.ndarray]
    expected: dict[str, np.ndarray]   # per mode (or "" for mode-less helpers)
    n_exhaustive: int
    n_edge: int
    n_random: int

    @property
    def size(self) -> int:
        return self.n_exhaustive + self.n_edge + self.n_random


def shift_cases(width: int) -> Cases:
    """(x, s) with 1 <= s <= width - 2 and |x| + 2^s <= INT_MAX (the helpers' precondition)."""
    rng = np.random.default_rng(SEED)
    imax, smax = 2 ** (width - 1) - 1, width - 2
    # exhaustive: x in [-2^10, 2^10], s in 1..12
    ex_x = np.tile(np.arange(-1024, 1025, dtype=np.int64), 12)
    ex_s = np.repeat(np.arange(1, 13, dtype=np.int64), 2049)
    # edges: the precondition limit, powers of two, ties (also the last ones below the limit)
    ed_x, ed_s = [], []
    for s in range(1, smax + 1):
        p, h, lim = 1 << s, 1 << (s - 1), imax - (1 << s)
        k = (lim - h) // p  # k*p + h is the largest tie <= lim
        base = {0, 1, 2, 3, lim, lim - 1, lim - 2, lim - h, lim - p, p, p - 1, p + 1, h, h - 1,
                h + 1, 3 * h, 3 * h - 1, 3 * h + 1, 5 * h, 5 * h - 1, 5 * h + 1,
                k * p, k * p + h, k * p + h - 1, k * p + h + 1, (k - 1) * p + h, (k - 1) * p,
                (k - 1) * p + h - 1, (k - 1) * p + h + 1}
        for v in sorted(base):
            for x in (v, -v):
                if abs(x) <= lim:
                    ed_x.append(x)
                    ed_s.append(s)
    # random: uniform over the allowed range, log-uniform magnitudes, constructed (near-)ties
    n = N_RANDOM
    rs = rng.integers(1, smax, size=n, endpoint=True)
    lim = imax - (np.int64(1) << rs)
    kind = rng.integers(0, 3, size=n)
    uni = rng.integers(-lim, lim, endpoint=True)
    logu = np.clip(_signed_loguniform(rng, n, width), -lim, lim)
    kk = rng.integers(-(lim >> rs), lim >> rs, endpoint=True)
    ties = np.clip(kk * (np.int64(1) << rs) + (np.int64(1) << (rs - 1))
                   + rng.integers(-1, 1, size=n, endpoint=True), -lim, lim)
    rx = np.select([kind == 0, kind == 1], [uni, logu], ties)
    x = np.concatenate([ex_x, np.array(ed_x, dtype=np.int64), rx])
    s = np.concatenate([ex_s, np.array(ed_s, dtype=np.int64), rs])
    xl, sl = x.tolist(), s.tolist()
    assert all(abs(a) + (1 << b) <= imax and 1 <= b <= smax for a, b in zip(xl, sl))
    expected = {m: np.array([fx.shift_round(a, b, m) for a, b in zip(xl, sl)], dtype=np.int64)
                for m in MODES}
    return Cases({"x": x, "s": s}, expected, len(ex_x), len(ed_x), n)


def div_cases(width: int) -> Cases:
    """(n, d) with d != 0 and n, d != INT_MIN (the helpers' precondition)."""
    rng = np.random.default_rng(SEED)
    imax = 2 ** (width - 1) - 1
    r = np.arange(-100, 101, dtype=np.int64)
    ex_n = np.repeat(r, len(r))
    ex_d = np.tile(r, len(r))
    keep = ex_d != 0
    ex_n, ex_d = ex_n[keep], ex_d[keep]
    half = imax // 2
    e = {0, 1, 2, 3, 4, 5, 7, imax, imax - 1, imax - 2, half, half + 1, half + 2, half - 1,
         2**16 - 1, 2**16, 2**16 + 1, 3 * 2**20, 2**(width - 2) + 1}
    ev = sorted({v for a in e for v in (a, -a)})
    ed = [(a, b) for a in ev for b in ev if b != 0]
    n = N_RANDOM
    kind = rng.integers(0, 3, size=n)
    rn = _signed_loguniform(rng, n, width)
    rd = _signed_loguniform(rng, n, width)
    rd[rd == 0] = 1
    un = rng.integers(-imax, imax, size=n, endpoint=True)
    # ties: d = 2m, n = q*d + m (n/d = q + 1/2), optionally off by one
    m = _signed_loguniform(rng, n, width - 1)
    m[m == 0] = 1
    dd = 2 * m
    bound = (imax - np.abs(m)) // np.abs(dd)
    q = np.where(rng.integers(0, 2, size=n) == 1,
                 rng.integers(-bound, bound, endpoint=True),
                 np.clip(_signed_loguniform(rng, n, width), -bound, bound))
    tn = np.clip(q * dd + m + np.where(kind == 2, rng.integers(-1, 1, size=n, endpoint=True), 0),
                 -imax, imax)
    nn = np.select([kind == 0, kind == 1], [rn, un], tn)
    nd = np.where(kind == 2, dd, rd)
    num = np.concatenate([ex_n, np.array([a for a, _ in ed], dtype=np.int64), nn])
    den = np.concatenate([ex_d, np.array([b for _, b in ed], dtype=np.int64), nd])
    nl, dl = num.tolist(), den.tolist()
    assert all(b != 0 and abs(a) <= imax and abs(b) <= imax for a, b in zip(nl, dl))
    expected = {mo: np.array([fx.div_round(a, b, mo) for a, b in zip(nl, dl)], dtype=np.int64)
                for mo in MODES}
    return Cases({"n": num, "d": den}, expected, len(ex_n), len(ed), n)


def _types(width_limit_unsigned: int = 32):
    """Every signed (2..32 bits) and unsigned (1..width_limit_unsigned bits) integer type."""
    return ([fixdt(True, w, 0) for w in range(2, 33)]
            + [fixdt(False, w, 0) for w in range(1, width_limit_unsigned + 1)])


def sat_cases(width: int) -> Cases:
    """(x, lo, hi) with [lo, hi] the stored range of a type; reference fixpt.saturate."""
    rng = np.random.default_rng(SEED)
    cmin, cmax = (I32_MIN, I32_MAX) if width == 32 else (I64_MIN, I64_MAX)
    types = _types(31 if width == 32 else 32)
    xs, ts = [], []
    for t in types:  # exhaustive: small words over [-300, 300]
        if t.word <= 8:
            xs += list(range(-300, 301))
            ts += [t] * 601
    n_ex = len(xs)
    for t in types:
        lo, hi = t.min_stored, t.max_stored
        for x in (lo - 2, lo - 1, lo, lo + 1, lo + 2, hi - 2, hi - 1, hi, hi + 1, hi + 2, 0, -1,
                  cmin, cmin + 1, cmax, cmax - 1):
            if cmin <= x <= cmax:
                xs.append(x)
                ts.append(t)
    n_ed = len(xs) - n_ex
    n = N_RANDOM
    ti = rng.integers(0, len(types), size=n)
    rx = _signed_loguniform(rng, n, width)
    rx[rng.integers(0, 1000, size=n) == 0] = cmin
    xs += rx.tolist()
    ts += [types[i] for i in ti.tolist()]
    x = np.array(xs, dtype=np.int64)
    lo = np.array([t.min_stored for t in ts], dtype=np.int64)
    hi = np.array([t.max_stored for t in ts], dtype=np.int64)
    want = np.array([fx.saturate(a, t) for a, t in zip(xs, ts)], dtype=np.int64)
    return Cases({"x": x, "lo": lo, "hi": hi}, {"": want}, n_ex, n_ed, n)


def wrap_cases(signed: bool) -> Cases:
    """(x, w) for any int64 x and 2 <= w <= 32 (signed) / 1 <= w <= 32; reference fixpt.wrap."""
    rng = np.random.default_rng(SEED)
    w_lo = 2 if signed else 1
    xs, ws = [], []
    for w in range(w_lo, 10):  # exhaustive: small words over [-600, 600]
        xs += list(range(-600, 601))
        ws += [w] * 1201
    n_ex = len(xs)
    for w in range(w_lo, 33):
        p, h = 1 << w, 1 << (w - 1)
        for v in (0, 1, h - 1, h, h + 1, p - 1, p, p + 1, 3 * h, 7 * p + h, I64_MAX, I64_MAX - h,
                  I64_MAX - p):
            xs += [v, -v]
            ws += [w, w]
        xs.append(I64_MIN)
        ws.append(w)
    n_ed = len(xs) - n_ex
    n = N_RANDOM
    rw = rng.integers(w_lo, 32, size=n, endpoint=True)
    rx = np.where(rng.integers(0, 2, size=n) == 1, _signed_loguniform(rng, n, 64),
                  rng.integers(I64_MIN, I64_MAX, size=n, endpoint=True, dtype=np.int64))
    xs += rx.tolist()
    ws += rw.tolist()
    types = {w: fixdt(signed, w, 0) for w in range(w_lo, 33)}
    want = np.array([fx.wrap(a, types[w]) for a, w in zip(xs, ws)], dtype=np.int64)
    return Cases({"x": np.array(xs, dtype=np.int64), "w": np.array(ws, dtype=np.int64)},
                 {"": want}, n_ex, n_ed, n)


_SPECIAL_DOUBLES = [0.0, -0.0, math.inf, -math.inf, math.nan, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5,
                    0.49999999999999994, -0.49999999999999994, 0.5000000000000001,
                    -0.5000000000000001, 1.0 - 2**-53, -(1.0 - 2**-53), 2.0**52 - 0.5,
                    -(2.0**52 - 0.5), 2.0**52 + 1, 2.0**53, -(2.0**53), 2.0**53 + 2, 2.0**63,
                    -(2.0**63), 2.0**64, 2.0**32 + 0.5, -(2.0**32 + 0.5), 1e300, -1e300,
                    1.7976931348623157e308, -1.7976931348623157e308, 5e-324, -5e-324,
                    2.2250738585072014e-308, 3 * 2.0**32 + 0.5, 3 * 2.0**40 + 2**31 + 0.5]


def _extreme_d2q_cases() -> tuple[list[float], list[int], list[tuple[bool, int]]]:
    """(x, F, (signed, w)) for extreme doubles and fraction lengths, every combination: the
    cases where scaling by 2^F in double would overflow or underflow (the bug of the former
    helpers, which took the scaled double), plus ties of subnormals scaled up to half-integers."""
    tiny = 5e-324
    big = 1.7976931348623157e308
    xs = [big, -big, tiny, -tiny, 3 * tiny, -3 * tiny, 5 * tiny, -5 * tiny, 2.2250738585072014e-308,
          -2.2250738585072014e-308, 2.225073858507201e-308, 1e308, -1e308, 1e-300, 2.0**63, -(2.0**63),
          math.nextafter(2.0**63, 0.0), -math.nextafter(2.0**63, 0.0), math.nextafter(2.0**63, math.inf),
          2.0**64, 2.0**62 + 2.0**10, -(2.0**53 - 1), 0.5, -0.5, 2.5, -2.5, 1.5, 0.25, -0.75,
          0.49999999999999994, -0.49999999999999994, 1e-5, -1e-5, 1e5, 0.0, -0.0, math.inf, -math.inf,
          math.nan]
    fs = [-992, -991, -200, -64, -63, -62, -54, -53, -52, -33, -32, -31, -11, -10, -2, -1, 0,
          1, 2, 10, 11, 31, 32, 33, 52, 53, 54, 62, 63, 64, 1000, 1072, 1073, 1074]
    types = [(True, 2), (True, 3), (True, 8), (True, 16), (True, 31), (True, 32),
             (False, 1), (False, 2), (False, 8), (False, 12), (False, 16), (False, 32)]
    out_x, out_f, out_t = [], [], []
    for x in xs:
        for f in fs:
            for ty in types:
                out_x.append(x)
                out_f.append(f)
                out_t.append(ty)
    return out_x, out_f, out_t


def d2q_cases(ovf: str) -> Cases:
    """Double inputs x with the fixed-point type ``fixdt(signed, w, F)`` they are quantized into.

    Each case is (x, F, type): the C helper gets x, F and the range (or word length) of the type;
    the reference is ``fixpt.quantize(x, fixdt(signed, w, F), mode, ovf)``. ``v = ldexp(x, F)``
    is the scaled value where that is exact (the exhaustive, edge and random cases); the extreme
    cases (:func:`_extreme_d2q_cases`) combine doubles such as +-DBL_MAX, subnormals, ties,
    values around 2^63, -0, inf and NaN with fraction lengths out to the bounds -992 and 1074 of R1, where
    ``ldexp(x, F)`` over- or underflows and only an exact computation is right.
    """
    rng = np.random.default_rng(SEED)
    vs: list[float] = []
    ts: list[tuple[bool, int]] = []
    small = [(True, 2), (True, 8), (True, 16), (True, 32), (False, 1), (False, 8), (False, 12),
             (False, 32)]
    grid = (np.arange(-4096, 4097) / 8.0).tolist()  # exhaustive: every multiple of 1/8 in [-512, 512]
    for t in small:
        vs += grid
        ts += [t] * len(grid)
    n_ex = len(vs)
    all_types = [(True, w) for w in range(2, 33)] + [(False, w) for w in range(1, 33)]
    for sg, w in all_types:
        lo, hi = (-(1 << (w - 1)), (1 << (w - 1)) - 1) if sg else (0, (1 << w) - 1)
        near = []
        for b in (float(lo), float(hi), float(lo - 1), float(hi + 1), float(hi + 2**w)):
            near += [b, b - 0.5, b + 0.5, math.nextafter(b, -math.inf), math.nextafter(b, math.inf),
                     math.nextafter(b + 0.5, math.inf), math.nextafter(b - 0.5, -math.inf)]
        for v in _SPECIAL_DOUBLES + near:
            vs.append(v)
            ts.append((sg, w))
    n_ed = len(vs) - n_ex
    n = N_RANDOM
    sg = rng.integers(0, 2, size=n) == 1
    w = np.where(sg, rng.integers(2, 32, size=n, endpoint=True),
                 rng.integers(1, 32, size=n, endpoint=True))
    lo = np.where(sg, -(np.int64(1) << (w - 1)), 0)
    hi = np.where(sg, (np.int64(1) << (w - 1)) - 1, (np.int64(1) << w) - 1)
    kind = rng.integers(0, 7, size=n)
    uni = rng.uniform(lo - 4.0, hi + 4.0)
    k = rng.integers(lo - 3, hi + 3, endpoint=True).astype(np.float64)
    up = np.where(rng.integers(0, 2, size=n) == 1, np.inf, -np.inf)
    tie = k + 0.5
    near_tie = np.nextafter(tie, up)
    near_int = np.nextafter(k, up)
    any_double = np.frombuffer(rng.bytes(8 * n), dtype=np.float64)  # every bit pattern
    small_q = rng.integers(-64, 64, size=n, endpoint=True) / 4.0
    rv = np.select([kind == 0, kind == 1, kind == 2, kind == 3, kind == 4, kind == 5],
                   [uni, tie, near_tie, near_int, any_double, small_q], k)
    vs += rv.tolist()
    ts += list(zip(sg.tolist(), w.tolist()))
    # the scaling F of each case: random for the random cases, where ldexp is exact
    fr = np.zeros(len(vs), dtype=np.int64)
    f_rand = rng.integers(-16, 48, size=n, endpoint=True)
    v_arr = np.array(vs, dtype=np.float64)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        xr = np.ldexp(v_arr[-n:], -f_rand)
        exact = np.isfinite(v_arr[-n:]) & (np.ldexp(xr, f_rand) == v_arr[-n:]) & (
            (xr == 0) | (np.abs(xr) >= 2.2250738585072014e-308))
    fr[-n:] = np.where(exact, f_rand, 0)
    x_arr = v_arr.copy()
    x_arr[-n:] = np.where(exact, xr, v_arr[-n:])
    ext_x, ext_f, ext_t = _extreme_d2q_cases()
    n_ed += len(ext_x)
    with np.errstate(over="ignore", under="ignore"):
        v_arr = np.concatenate([v_arr, np.ldexp(np.array(ext_x), np.array(ext_f))])
    x_arr = np.concatenate([x_arr, np.array(ext_x, dtype=np.float64)])
    fr = np.concatenate([fr, np.array(ext_f, dtype=np.int64)])
    ts += ext_t
    types = {}
    want = {}
    xl, fl = x_arr.tolist(), fr.tolist()
    for m in MODES:
        col = []
        for x, f, (s, wd) in zip(xl, fl, ts):
            t = types.get((s, wd, f))
            if t is None:
                t = types[(s, wd, f)] = fixdt(s, wd, f)
            col.append(fx.quantize(x, t, m, ovf))
        want[m] = np.array(col, dtype=np.int64)
    sgn = np.array([s for s, _ in ts], dtype=np.int64)
    wds = np.array([wd for _, wd in ts], dtype=np.int64)
    los = np.where(sgn == 1, -(np.int64(1) << (wds - 1)), 0)
    his = np.where(sgn == 1, (np.int64(1) << (wds - 1)) - 1, (np.int64(1) << wds) - 1)
    inputs = {"v": v_arr, "x": x_arr, "F": fr, "signed": sgn, "w": wds, "lo": los, "hi": his}
    return Cases(inputs, want, n_ex, n_ed, n)


# ----------------------------------------------------------------------------- bit-exactness
@pytest.mark.parametrize("width", [32, 64])
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.sil
def test_shr_matches_shift_round(rt, cases, mode, width):
    c = cases(shift_cases, width)
    got = rt.call(f"mbd_shr_{mode}_i{width}", c.inputs["x"], c.inputs["s"])
    assert_same(got, c.expected[mode], f"mbd_shr_{mode}_i{width}", **c.inputs)
    assert c.n_random >= N_RANDOM and c.n_exhaustive == 2049 * 12


@pytest.mark.parametrize("width", [32, 64])
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.sil
def test_div_matches_div_round(rt, cases, mode, width):
    c = cases(div_cases, width)
    got = rt.call(f"mbd_div_{mode}_i{width}", c.inputs["n"], c.inputs["d"])
    assert_same(got, c.expected[mode], f"mbd_div_{mode}_i{width}", **c.inputs)
    assert c.n_random >= N_RANDOM


@pytest.mark.parametrize("width", [32, 64])
@pytest.mark.sil
def test_sat_matches_saturate(rt, cases, width):
    c = cases(sat_cases, width)
    got = rt.call(f"mbd_sat_i{width}", c.inputs["x"], c.inputs["lo"], c.inputs["hi"])
    assert_same(got, c.expected[""], f"mbd_sat_i{width}", **c.inputs)
    assert c.n_random >= N_RANDOM


@pytest.mark.parametrize("signed", [True, False], ids=["s", "u"])
@pytest.mark.sil
def test_wrap_matches_wrap(rt, cases, signed):
    c = cases(wrap_cases, signed)
    name = "mbd_wrap_s_i64" if signed else "mbd_wrap_u_i64"
    got = rt.call(name, c.inputs["x"], c.inputs["w"])
    assert_same(got, c.expected[""], name, **c.inputs)
    assert c.n_random >= N_RANDOM


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.sil
def test_d2q_matches_quantize_saturate(rt, cases, mode):
    c = cases(d2q_cases, "saturate")
    got = rt.call(f"mbd_d2q_{mode}", c.inputs["x"], c.inputs["F"], c.inputs["lo"], c.inputs["hi"])
    assert_same(got, c.expected[mode], f"mbd_d2q_{mode}", **c.inputs)
    assert c.n_random >= N_RANDOM


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.sil
def test_d2q_wrap_matches_quantize_wrap(rt, cases, mode):
    c = cases(d2q_cases, "wrap")
    got = rt.call(f"mbd_d2q_wrap_{mode}", c.inputs["x"], c.inputs["F"], c.inputs["w"],
                  c.inputs["signed"])
    assert_same(got, c.expected[mode], f"mbd_d2q_wrap_{mode}", **c.inputs)
    assert c.n_random >= N_RANDOM


@pytest.mark.sil  # checks the inputs of the C runs above, at their cost (computing them): their tier
def test_case_counts_and_coverage_of_the_limits(cases):
    """Every family has its exhaustive, edge and >= N_RANDOM random cases, and the edge cases
    reach the limits of the preconditions (printed with -s)."""
    for width in (32, 64):
        imax = 2 ** (width - 1) - 1
        c = cases(shift_cases, width)
        x, s = c.inputs["x"].tolist(), c.inputs["s"].tolist()
        assert any(abs(a) + (1 << b) == imax for a, b in zip(x, s))  # |x| + 2^s == INT_MAX
        assert set(s) == set(range(1, width - 1))
        c = cases(div_cases, width)
        n, d = c.inputs["n"].tolist(), c.inputs["d"].tolist()
        assert -imax in n and imax in n and -imax in d and imax in d
        assert sum(2 * (abs(a) % abs(b)) > imax for a, b in zip(n, d)) > 100  # 2|r| overflows
    families = {f"shr i{w}": cases(shift_cases, w) for w in (32, 64)}
    families.update({f"div i{w}": cases(div_cases, w) for w in (32, 64)})
    families.update({f"sat i{w}": cases(sat_cases, w) for w in (32, 64)})
    families.update({"wrap_s": cases(wrap_cases, True), "wrap_u": cases(wrap_cases, False)})
    families.update({"d2q": cases(d2q_cases, "saturate"), "d2q_wrap": cases(d2q_cases, "wrap")})
    for name, c in families.items():
        assert c.n_random >= N_RANDOM and c.n_exhaustive > 0 and c.n_edge > 0
        print(f"{name:9s} exhaustive {c.n_exhaustive:7d}  edge {c.n_edge:6d}  random "
              f"{c.n_random:7d}  modes {len(c.expected)}  per build {c.size * len(c.expected):8d}")


@pytest.mark.sil  # checks the inputs of the C runs above, at their cost (computing them): their tier
def test_d2q_cases_exercise_ties_and_scaling(cases):
    """The double cases really contain exact ties, non-finite values and scaled inputs."""
    c = cases(d2q_cases, "saturate")
    v = c.inputs["v"]
    with np.errstate(invalid="ignore"):
        ties = np.sum(np.isfinite(v) & (v - np.floor(v) == 0.5))
    assert ties > 20_000
    assert np.isnan(v).sum() > 0 and np.isinf(v).sum() > 0
    assert np.count_nonzero(c.inputs["F"]) > N_RANDOM // 2
    # the extreme cases: scaling in double would overflow or underflow
    x = c.inputs["x"]
    assert np.sum(np.isfinite(x) & np.isinf(v)) > 1000
    assert np.sum((x != 0) & (v == 0)) > 1000


def test_d2q_of_the_reported_extremes():
    """The two reported cases, by name: ufix12_En2 wrap of 1e308 is 0 (1e308 * 4 is a multiple
    of 2^12; scaling in double gave inf and so 4095), and sfix16_E4 ceiling of 5e-324 is 1 (the
    scaled 5e-324 * 2^-4 underflowed to 0)."""
    assert fx.quantize(1e308, "ufix12_En2", "nearest", "wrap") == 0
    assert fx.quantize(5e-324, "sfix16_E4", "ceiling", "saturate") == 1


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.sil
def test_d2q_reported_extremes_in_c(rt, mode):
    """ufix12_En2 wrap of 1e308 and sfix16_E4 of 5e-324 in every mode, C against mbd.fixpt."""
    x = np.array([1e308, -1e308, 5e-324, -5e-324])
    f = np.array([2, 2, -4, -4])
    w = np.array([12, 12, 16, 16])
    sg = np.array([0, 0, 1, 1])
    want = [fx.quantize(1e308, "ufix12_En2", mode, "wrap"), fx.quantize(-1e308, "ufix12_En2", mode, "wrap"),
            fx.quantize(5e-324, "sfix16_E4", mode, "wrap"), fx.quantize(-5e-324, "sfix16_E4", mode, "wrap")]
    assert_same(rt.call(f"mbd_d2q_wrap_{mode}", x, f, w, sg), np.array(want), f"mbd_d2q_wrap_{mode}", x=x, f=f)
    lo = np.array([0, 0, -(2**15), -(2**15)])
    hi = np.array([4095, 4095, 2**15 - 1, 2**15 - 1])
    want = [fx.quantize(1e308, "ufix12_En2", mode), fx.quantize(-1e308, "ufix12_En2", mode),
            fx.quantize(5e-324, "sfix16_E4", mode), fx.quantize(-5e-324, "sfix16_E4", mode)]
    assert_same(rt.call(f"mbd_d2q_{mode}", x, f, lo, hi), np.array(want), f"mbd_d2q_{mode}", x=x, f=f)


@pytest.mark.sil
def test_d2b_is_zero_for_nan_and_zeros(rt):
    """R7/R11: a double is true iff nonzero and not NaN (the former printed ``!= 0.0`` gave 1
    for NaN)."""
    v = np.array([math.nan, -math.nan, 0.0, -0.0, 5e-324, -5e-324, 1.0, -math.inf, math.inf, 1e308])
    want = np.array([fx.quantize(float(x), "boolean") for x in v])
    assert want.tolist() == [0, 0, 0, 0, 1, 1, 1, 1, 1, 1]
    assert_same(rt.call("mbd_d2b", v), want, "mbd_d2b", v=v)


@pytest.mark.sil
def test_ubsan_is_active(runtimes):
    """The sanitizer reports: a deliberate signed overflow outside the header is caught on fd 2
    (so the absence of reports during the comparisons means something)."""
    r = runtimes[1]
    if not r.sanitized:
        pytest.skip("no UBSan runtime for the cffi compiler")
    with stderr_fd_captured() as err:
        r.lib.t_ub_probe(2**31 - 1)
    assert "runtime error: signed integer overflow" in err[0]


# ----------------------------------------------------------------------------- header text
def without_wide_section(text: str) -> str:
    """The header without its ``#if !MBD_HAS_INT64`` section (the 32-bit-only wide helpers, which
    tests/codegen/test_no_int64.py declares and checks)."""
    start = text.index("#if !MBD_HAS_INT64\n")
    end = text.index("#endif /* !MBD_HAS_INT64 */", start)
    return text[:start] + text[end:]


def test_header_declares_exactly_the_api():
    text = without_wide_section(HEADER.read_text())
    sigs = header_signatures(text)
    assert sigs == API
    assert len(re.findall(r"^static inline", text, re.MULTILINE)) == len(API)


def test_header_documents_every_function():
    lines = HEADER.read_text().splitlines()
    for i, ln in enumerate(lines):
        if ln.startswith("static inline"):
            assert lines[i - 1].rstrip().endswith("*/"), f"no comment above: {ln}"


def test_header_includes_and_guards():
    text = HEADER.read_text()
    assert text.lstrip().startswith("/*")
    assert re.search(r"^#ifndef MBD_FIXPT_H\n#define MBD_FIXPT_H$", text, re.MULTILINE)
    includes = re.findall(r"^\s*#\s*include\s*(\S+)", text, re.MULTILINE)
    assert includes == ["<stdint.h>", "<math.h>"]
    start = text.index("#if MBD_USE_FLOAT\n")
    end = text.index("#endif /* MBD_USE_FLOAT */")
    assert start < text.index("#include <math.h>") < end
    pos = {name: text.index(f"static inline {API[name][0]} {name}(") for name in API}
    assert all(start < pos[name] < end for name in FLOAT_API)
    assert all(pos[name] < start for name in set(API) - FLOAT_API)


# ----------------------------------------------------------------------------- compilers
@pytest.fixture
def c_dir(tmp_path):
    def make(arith: int, use_float: int) -> Path:
        d = tmp_path / f"a{arith}f{use_float}"
        d.mkdir()
        (d / "mbd_target.h").write_text(target_header(arith, use_float))
        (d / "use_all.c").write_text(use_all_source())
        return d
    return make


def _compile(cc: str, d: Path, extra: list[str]) -> subprocess.CompletedProcess:
    cmd = [cc, *STRICT_FLAGS, *extra, f"-I{d}", f"-I{RUNTIME_DIR}", "-c", str(d / "use_all.c"),
           "-o", str(d / "use_all.o")]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


COMPILERS = {
    "gcc": ([], 1),
    "clang": ([], 1),
    "arm-none-eabi-gcc": (["-mcpu=cortex-m4", "-mthumb"], 1),
    "avr-gcc": (["-mmcu=atmega2560"], 0),  # 32-bit double: no double helpers
}


@pytest.mark.parametrize("arith", [1, 0], ids=["arith_shift", "portable_shift"])
@pytest.mark.parametrize("cc", list(COMPILERS))
@pytest.mark.sil
def test_compiles_warning_free(cc, arith, c_dir):
    require(cc)
    flags, use_float = COMPILERS[cc]
    d = c_dir(arith, use_float)
    for opt in ("-O0", "-O2", "-Os"):
        res = _compile(cc, d, [*flags, opt])
        assert res.returncode == 0 and not res.stderr.strip(), f"{cc} {opt}:\n{res.stderr}"
    if cc in ("gcc", "clang"):  # and it links and runs on the host
        exe = d / "use_all"
        res = subprocess.run([cc, *STRICT_FLAGS, "-O2", f"-I{d}", f"-I{RUNTIME_DIR}",
                              str(d / "use_all.c"), "-lm", "-o", str(exe)],
                             capture_output=True, text=True, timeout=120)
        assert res.returncode == 0 and not res.stderr.strip(), res.stderr
        assert subprocess.run([str(exe)], timeout=60).returncode == 0


@pytest.mark.sil
def test_avr_refuses_double_helpers(c_dir):
    """avr-gcc 5.4's double is 32 bits: MBD_USE_FLOAT=1 must fail to compile, not miscompute."""
    require("avr-gcc")
    res = _compile("avr-gcc", c_dir(1, 1), ["-mmcu=atmega2560"])
    assert res.returncode != 0 and "mbd_fixpt_double_must_be_64_bits" in res.stderr


@pytest.mark.sil
def test_missing_target_profile_is_an_error(tmp_path):
    cc = shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        pytest.skip("no host C compiler")
    src = tmp_path / "t.c"
    src.write_text('#include "mbd_fixpt.h"\nint main(void) { return 0; }\n')
    res = subprocess.run([cc, *STRICT_FLAGS, f"-I{RUNTIME_DIR}", "-c", str(src), "-o",
                          str(tmp_path / "t.o")], capture_output=True, text=True, timeout=60)
    assert res.returncode != 0 and "MBD_ARITHMETIC_SHIFT is not defined" in res.stderr


@pytest.mark.parametrize("arith,use_float", [(1, 1), (0, 1), (0, 0)])
def test_cppcheck_clean(arith, use_float, c_dir):
    require("cppcheck")
    d = c_dir(arith, use_float)
    for target in (d / "use_all.c", HEADER):
        cmd = ["cppcheck", *CPPCHECK_FLAGS, f"-I{d}", f"-I{RUNTIME_DIR}",
               f"-DMBD_ARITHMETIC_SHIFT={arith}", f"-DMBD_USE_FLOAT={use_float}", str(target)]
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        assert res.returncode == 0 and not res.stderr.strip(), f"{target.name}:\n{res.stderr}"
