"""Efficiency of the generated C: the cruise-control PI step against a hand-written one.

Both are compiled at -O2 on the host, driven by the same input sequence (a speed that wanders
around the set speed, with a drop every 1000 steps that saturates the throttle), and must give
identical outputs and states (the hand-written PI has the same types and the same saturation:
``benchmarks/handwritten/pi_fixed.c``). ``valgrind --tool=callgrind --toggle-collect=<step>``
counts the instructions executed inside the step function only; ``size`` measures each object.

Prints instructions per step, ROM (text + data) of each object, their ratios (target: generated
<= 1.2x hand-written for both), and the wall time to generate and compile every ECU.
Usage: ``python benchmarks/codegen_efficiency.py [--steps N]``.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# the project folder: models/ is project data, not installed (run as python benchmarks/<name>.py)
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ROOT = Path(__file__).resolve().parents[1]
HAND = ROOT / "benchmarks" / "handwritten"
CFLAGS = ["-std=c99", "-O2", "-fno-wrapv", "-DMBD_HOST_BUILD"]

DRIVER_COMMON = r"""
#include <stdio.h>
#include <stdlib.h>
#include <stdint.h>
static int16_t speed(uint32_t *x, long i)
{
    *x = *x * 1103515245u + 12345u;
    if (i % 1000 < 50) {
        return (int16_t)(5120 - 2560);        /* 10 m/s below the set speed: saturates */
    }
    return (int16_t)(5120 + (int32_t)((*x >> 16) % 512u) - 256);   /* 20 m/s +- 1 m/s */
}
"""

GENERATED_DRIVER = DRIVER_COMMON + r"""
#include "cruise_ctrl.h"
int main(int argc, char **argv)
{
    long n = argc > 1 ? atol(argv[1]) : 100000L, i;
    uint32_t x = 12345u;
    long long sum = 0;
    cruise_ctrl_state_t s;
    cruise_ctrl_in_t in;
    cruise_ctrl_out_t out;
    cruise_ctrl_init(&s);
    in.v_ref = 5120;
    for (i = 0; i < n; ++i) {
        in.v = speed(&x, i);
        cruise_ctrl_step_10ms(&s, &cruise_ctrl_cal_default, &in, &out);
        sum += out.u;
    }
    printf("%lld %ld\n", sum, (long)s.pi_xi);
    return 0;
}
"""

HAND_DRIVER = DRIVER_COMMON + r"""
#include "pi_fixed.h"
int main(int argc, char **argv)
{
    long n = argc > 1 ? atol(argv[1]) : 100000L, i;
    uint32_t x = 12345u;
    long long sum = 0;
    const pi_cal_t cal = {32768u, 33554u, 41943u};
    pi_state_t s = {INT32_C(2831134)};
    int16_t u;
    for (i = 0; i < n; ++i) {
        pi_step(&s, &cal, 5120, speed(&x, i), &u);
        sum += u;
    }
    printf("%lld %ld\n", sum, (long)s.xi);
    return 0;
}
"""


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw)


def build(work: Path, name: str, sources: list[Path], driver: str, includes: list[Path]) -> tuple[Path, Path]:
    """Compile the step's translation unit to an object (for size) and link a driver."""
    inc = [f"-I{p}" for p in includes]
    obj = work / f"{name}.o"
    run(["gcc", *CFLAGS, *inc, "-c", str(sources[0]), "-o", str(obj)])
    drv = work / f"{name}_driver.c"
    drv.write_text(driver)
    exe = work / f"{name}_bench"
    run(["gcc", *CFLAGS, *inc, str(drv), str(obj), "-o", str(exe)])
    return obj, exe


def rom(obj: Path) -> tuple[int, int]:
    """(text + data, data + bss) of an object, from ``size``."""
    out = run(["size", str(obj)]).stdout.splitlines()[1].split()
    text, data, bss = int(out[0]), int(out[1]), int(out[2])
    return text + data, data + bss


def instructions(exe: Path, function: str, steps: int, work: Path) -> float:
    out = work / f"{exe.name}.callgrind"
    run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", f"--toggle-collect={function}",
         str(exe), str(steps)])
    totals = re.search(r"^(?:totals|summary):\s+(\d+)", out.read_text(), flags=re.M)
    return int(totals.group(1)) / steps


def generate_and_compile_all(work: Path) -> tuple[float, int]:
    """Wall time to generate every ECU and compile every generated .c (and how many files)."""
    from codegen.package import generate_ecu
    from models.ecus import ECUS

    t0 = time.perf_counter()
    count = 0
    for ecu in ECUS.values():
        gen = generate_ecu(ecu, work / "all")
        for c_file in sorted(gen.path.glob("*.c")):
            run(["gcc", *CFLAGS, f"-I{gen.path}", "-c", str(c_file), "-o", str(work / f"{c_file.stem}.o")])
            count += 1
    return time.perf_counter() - t0, count


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000)
    args = ap.parse_args(argv)
    for tool in ("gcc", "size", "valgrind"):
        if shutil.which(tool) is None:
            print(f"codegen_efficiency: {tool} is not installed", file=sys.stderr)
            return 2
    with tempfile.TemporaryDirectory(prefix="mbd-eff-") as tmp:
        work = Path(tmp)
        from codegen.package import generate_ecu
        from models.ecus import ECUS

        gen = generate_ecu(ECUS["adas"], work / "gen")
        g_obj, g_exe = build(work, "generated", [gen.path / "cruise_ctrl.c"], GENERATED_DRIVER, [gen.path])
        h_obj, h_exe = build(work, "hand", [HAND / "pi_fixed.c"], HAND_DRIVER, [HAND])
        g_out, h_out = run([str(g_exe), str(args.steps)]).stdout, run([str(h_exe), str(args.steps)]).stdout
        if g_out != h_out:
            print(f"the hand-written PI does not compute what the generated one does: {g_out!r} vs {h_out!r}")
            return 1
        g_ir = instructions(g_exe, "cruise_ctrl_step_10ms", args.steps, work)
        h_ir = instructions(h_exe, "pi_step", args.steps, work)
        (g_rom, g_ram), (h_rom, h_ram) = rom(g_obj), rom(h_obj)
        wall, files = generate_and_compile_all(work)
    print(f"cruise-control PI step, gcc -O2, {args.steps} steps, identical outputs: {g_out.strip()}")
    print(f"  {'':<14}{'instr/step':>12}{'ROM [B]':>10}{'RAM [B]':>10}")
    print(f"  {'generated':<14}{g_ir:>12.1f}{g_rom:>10}{g_ram:>10}")
    print(f"  {'hand-written':<14}{h_ir:>12.1f}{h_rom:>10}{h_ram:>10}")
    print(f"generated / hand-written: instructions {g_ir / h_ir:.2f}x, ROM {g_rom / h_rom:.2f}x (target <= 1.2)")
    print(f"generate and compile every ECU ({files} C files): {wall:.2f} s")
    return 0 if g_ir / h_ir <= 1.2 and g_rom / h_rom <= 1.2 else 1


if __name__ == "__main__":
    sys.exit(main())
