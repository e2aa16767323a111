"""Checks and metrics of generated components, on the compilers the code is meant for.

* :func:`find_floating_point`: every ``float``/``double`` type and floating literal in a
  component's C, found by parsing it (pycparser) after preprocessing it with gcc against a fake
  minimal libc that has the ECU profile's limits; a fixed-point component must have none.
* :func:`measure_component_memory`: the ROM and RAM a component needs on its ECU, compiled with
  the target's own compiler (:data:`codegen.profiles.TARGET_TOOLCHAINS`) and nothing else
  (defined in :mod:`codegen.memory`, re-exported here).
* :func:`component_lines`: the lines of a component's ``.c`` and ``.h``.

The name of this module shadows the standard library's ``inspect`` only for a script run from
inside ``codegen/``; imported as ``codegen.inspect`` (absolute imports) it shadows nothing.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path

# ROM and RAM live in codegen.memory (codegen's summary line measures with them too); these names
# stay importable from here
from codegen.memory import (MemoryUse, ObjectSize, interface_probe, measure_component_memory,  # noqa: F401
                            measure_size, stack_frames, toolchain_for)
from codegen.memory import resolve_profile as _profile
from codegen.package import RUNTIME_HEADER, TARGET_HEADER
from codegen.profiles import TargetProfile
from mbd.errors import CodegenError
from mbd.ir import FLOAT_FUNCTIONS

#: the math functions the printer may call, declared by the fake <math.h>: the IR's ``call``
#: functions (``mbd.ir.FLOAT_FUNCTIONS``) and the printer's own ``fabs`` and ``fmod``
_MATH_FUNCTIONS = tuple(f for f, n in FLOAT_FUNCTIONS.items() if n == 1) + ("fabs",)
_MATH_FUNCTIONS_2 = tuple(f for f, n in FLOAT_FUNCTIONS.items() if n == 2) + ("fmod",)


# ===================================================================== floating point
def write_fake_libc(folder: "str | Path", profile: TargetProfile) -> Path:
    """A minimal ``<stdint.h>``, ``<stdbool.h>``, ``<limits.h>`` and ``<math.h>`` that pycparser can
    parse, with the limits of ``profile``, in ``<folder>/fakeinc_<profile>/`` (returned)."""
    inc = Path(folder) / f"fakeinc_{profile.name}"
    inc.mkdir(parents=True, exist_ok=True)
    ints = "\n".join([
        "typedef signed char int8_t; typedef short int16_t; typedef int int32_t; typedef long long int64_t;",
        "typedef unsigned char uint8_t; typedef unsigned short uint16_t; typedef unsigned int uint32_t;",
        "typedef unsigned long long uint64_t;",
        "typedef int int_fast8_t; typedef int int_fast16_t; typedef long int_fast32_t;",
        "typedef unsigned int uint_fast8_t; typedef unsigned int uint_fast16_t; typedef unsigned long uint_fast32_t;",
        "#define INT8_MIN (-128)", "#define INT8_MAX 127", "#define INT16_MIN (-32768)", "#define INT16_MAX 32767",
        "#define INT32_MIN (-2147483647-1)", "#define INT32_MAX 2147483647", "#define UINT8_MAX 255",
        "#define UINT16_MAX 65535", "#define UINT32_MAX 4294967295u", "#define INT64_MAX 9223372036854775807",
        "#define INT64_MIN (-9223372036854775807-1)", "#define UINT64_MAX 18446744073709551615u",
        "#define INT32_C(x) x", "#define UINT32_C(x) x", "#define INT64_C(x) x", "#define UINT64_C(x) x"])
    (inc / "stdint.h").write_text(ints + "\n", encoding="ascii")
    (inc / "stdbool.h").write_text("typedef _Bool bool;\n#define true 1\n#define false 0\n", encoding="ascii")
    (inc / "limits.h").write_text(f"#define CHAR_BIT {profile.char_bits}\n#define SHRT_MAX {profile.shrt_max}\n"
                                  f"#define INT_MAX {profile.int_max}\n#define LONG_MAX {profile.long_max}\n",
                                  encoding="ascii")
    math = [f"double {f}(double);" for f in _MATH_FUNCTIONS] + [f"double {f}(double, double);" for f in _MATH_FUNCTIONS_2]
    (inc / "math.h").write_text("\n".join(math) + "\n#define HUGE_VAL (__builtin_huge_val())\n", encoding="ascii")
    return inc


def preprocess(c_file: "str | Path", include_dir: "str | Path", profile: TargetProfile, work_dir: "str | Path",
               line_markers: bool = True) -> str:
    """``gcc -E`` of a generated C file against the fake libc of ``profile`` (written into
    ``work_dir``): text pycparser parses. A CodegenError if gcc is missing or fails."""
    gcc = shutil.which("gcc")
    if gcc is None:
        raise CodegenError("gcc is needed to preprocess the generated C (it is not installed)")
    inc = write_fake_libc(work_dir, profile)
    cmd = [gcc, "-E", *([] if line_markers else ["-P"]), "-std=c99", "-nostdinc", "-I", str(inc),
           "-I", str(include_dir), "-DMBD_HOST_BUILD", str(c_file)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise CodegenError(f"{c_file}: gcc -E failed:\n{r.stderr.strip()}")
    return r.stdout


def find_floating_point(c_file: "str | Path", include_dir: "str | Path", profile: "TargetProfile | str") -> list[str]:
    """Every floating-point type (``float``, ``double``) and floating literal in a C file, as
    ``<file>:<line>: type double`` / ``<file>:<line>: literal 1.5``, in source order; empty when
    there is none (what a fixed-point component must give).

    The file is preprocessed with ``gcc -E`` against a fake minimal libc with the limits of
    ``profile`` (the ECU's, so the ``mbd_target.h`` guards pass) and parsed with pycparser.
    Counted: the file and the headers it includes from ``include_dir`` (the component's own
    header). Not counted: the fake libc's declarations, and the two ECU-wide headers, which carry
    floating point whenever *some* component of the ECU computes in it: ``mbd_target.h`` (a
    compile-time check of ``sizeof(double)``) and the runtime ``mbd_fixpt.h`` (its ``static
    inline`` double -> fixed helpers; a component that calls one passes it a ``double``
    expression, which is in its own code and is found there). Raises CodegenError if gcc or
    pycparser is missing, or if the file does not preprocess or parse.
    """
    try:
        from pycparser import c_ast, c_parser
    except ImportError as e:  # pragma: no cover - pycparser comes with cffi
        raise CodegenError(f"pycparser is needed to check the generated C for floating point: {e}") from None
    try:
        ParseError = c_parser.ParseError                   # pycparser 3
    except AttributeError:  # pragma: no cover
        from pycparser.plyparser import ParseError         # pycparser 2
    profile = _profile(profile)
    c_file = Path(c_file)
    with tempfile.TemporaryDirectory(prefix="mbd-float-") as tmp:
        text = preprocess(c_file, include_dir, profile, tmp)
        fake = (str(Path(tmp)), str(Path(tmp).resolve()))  # gcc names the headers by the -I given
        try:
            ast = c_parser.CParser().parse(text, filename=str(c_file))
        except ParseError as e:
            raise CodegenError(f"{c_file}: the preprocessed C does not parse: {e}") from None
    ecu_wide = {(Path(include_dir) / h).resolve() for h in (RUNTIME_HEADER, TARGET_HEADER)}
    found: list[str] = []

    def where(node) -> str | None:
        coord = node.coord
        file = Path(coord.file) if coord is not None and coord.file else c_file
        if str(file).startswith(tuple(f + "/" for f in fake)) or file.resolve() in ecu_wide:
            return None
        return f"{file.name}:{coord.line if coord is not None else 0}"

    class Floats(c_ast.NodeVisitor):
        def visit_IdentifierType(self, node):
            if {"float", "double"} & set(node.names):
                w = where(node)
                if w:
                    found.append(f"{w}: type {' '.join(node.names)}")

        def visit_Constant(self, node):
            if node.type in ("float", "double", "long double"):
                w = where(node)
                if w:
                    found.append(f"{w}: literal {node.value}")

    Floats().visit(ast)
    return found


# ===================================================================== floating point in the object
#: runtime-library routines a compiler calls for float or double arithmetic and conversions on a
#: target without (or not using) an FPU: ARM's EABI helpers (__aeabi_dadd, __aeabi_f2iz, ...)
#: and libgcc's soft-float ones (__adddf3, __mulsf3, __fixdfsi, __floatsidf, ... on AVR and hosts)
_SOFT_FLOAT = re.compile(r"^(__aeabi_(d|f|[lu]?[il]2[df]|[df]2)\w*|__\w*(sf|df|tf)\d?|__(fix|float)\w*(sf|df)\w*)$")


def find_float_calls(c_file: "str | Path", include_dir: "str | Path", profile: "TargetProfile | str") -> list[str] | None:
    """The floating-point runtime routines the compiled object of ``c_file`` calls, on the
    profile's compiler (:func:`toolchain_for`): a second, object-level check beside
    :func:`find_floating_point`, which reads the source. A float operation the source check could
    miss (one hidden in a macro of a header it does not parse) still ends up as a call on a
    soft-float target such as the Cortex-M4 ABI ``arm-none-eabi-gcc`` defaults to. Reads the
    undefined symbols with the toolchain's ``nm``. None when no compiler or ``nm`` is installed; a
    file that does not build there is a :class:`CodegenError`."""
    tc = toolchain_for(_profile(profile))
    if tc is None:
        return None
    nm = shutil.which(tc.nm)
    if nm is None:
        return None
    c_file = Path(c_file)
    with tempfile.TemporaryDirectory(prefix="mbd-nm-") as tmp:
        obj = Path(tmp) / (c_file.stem + ".o")
        cmd = [tc.cc, *tc.flags, "-c", str(c_file), "-o", str(obj), "-I", str(include_dir)]
        built = subprocess.run(cmd, capture_output=True, text=True)
        if built.returncode != 0:
            # not "no tool": the object check could not be made, and a caller must not pass it
            raise CodegenError(f"{c_file.name} does not compile with {tc.cc} for the float check:\n"
                               f"{built.stderr.strip()[:2000]}")
        out = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True)
    if out.returncode != 0:
        return None
    symbols = [line.split()[-1] for line in out.stdout.splitlines() if line.strip()]
    return sorted(s for s in symbols if _SOFT_FLOAT.match(s))


# ===================================================================== size of the source
def component_lines(ecu_dir: "str | Path", component: str) -> int:
    """Lines of ``<component>.c`` plus ``<component>.h`` (newline characters, as the manifest's
    ``files.<name>.lines`` counts them)."""
    total = 0
    for suffix in (".c", ".h"):
        path = Path(ecu_dir) / f"{component}{suffix}"
        try:
            total += path.read_bytes().count(b"\n")
        except OSError as e:
            raise CodegenError(f"{path}: cannot read the generated component: {e.strerror or e}") from None
    return total
