"""Randomized differential testing of the whole toolchain, from the command line (issue 9, section 7).

Draws ``-n`` random valid controller diagrams from ``--seed`` (``difftest.fuzz``): fixed-point, integer,
boolean, double and single types and mixed fixed/float ops, extreme doubles and NaN/inf on floating
inports, multi-rate components with offsets and rate transitions both ways, non-default
calibrations, Lookup1D and Lookup2D. Each batch of ``--batch`` components is packaged as one ECU
folder (manifest included) and built by ``sil.build.build_components`` (the interface check of
every component) with UBSan, gcc and clang in turn, every other batch also compiled with the strict
warning flags and -Werror. C and MIL-fixed are stepped side by side for ``--steps`` base ticks
(bit for bit; two NaNs are equal). ``--loops`` small accelerated-SIL closed loops with plant-side
lookups are checked too.

Prints the counts per block kind, type family and feature, the mismatches, sanitizer reports, build
errors (with their reason and the known defect of issue 9 each maps to), the rejected draws, and a
last line ``N passed, N failed``; exits 1 on any failure.

Switches: ``--avoid-known`` steers the generator around the patterns of the known open defects
(``difftest.fuzz.KNOWN_DEFECTS``; ``--avoid NAME`` one by one); ``--without FEATURE`` stops drawing a
feature of ``difftest.fuzz.FEATURES``. The default draws everything. ``--shrink`` reduces every failure
to a minimal diagram and prints it; ``--save`` keeps it under ``tests/sil/regressions/`` as a
strict-xfail replay; ``--no-interface-check`` (a diagnostic, never a result) builds without
sil.build's interface check to look behind its refusals; ``--failures FILE`` writes the failures (spec, seed, status, message) as JSON.

Progress goes to stderr (``vmodel.progress``): on a terminal a bar with the diagrams checked and an
ETA, otherwise a line per failure and per batch of results, and a line when nothing was said for 5 s;
``--quiet`` silences it.

Usage: ``python benchmarks/differential.py -n 200 [--seed S] [--jobs J] [--avoid-known] [--shrink --save]``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

# the campaign generator is test tooling (tests/difftest), not part of the installed packages
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from difftest import fuzz  # noqa: E402

from vmodel.progress import Progress  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", "--n", type=int, default=200, help="diagrams to check (default 200)")
    ap.add_argument("--seed", type=int, default=20261213)
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--steps", type=int, default=500, help="base ticks per diagram (default 500)")
    ap.add_argument("--max-blocks", type=int, default=14)
    ap.add_argument("--batch", type=int, default=20, help="components per ECU folder and extension")
    ap.add_argument("--loops", type=int, default=5, help="closed loops with plant-side lookups (default 5)")
    ap.add_argument("--avoid-known", action="store_true", help="steer around every known open defect")
    ap.add_argument("--avoid", action="append", default=[], choices=sorted(fuzz.KNOWN_DEFECTS),
                    help="steer around one known defect pattern (repeatable)")
    ap.add_argument("--without", action="append", default=[], choices=sorted(fuzz.FEATURES),
                    help="do not draw this feature (repeatable)")
    ap.add_argument("--no-interface-check", action="store_true",
                    help="diagnostic: build without sil.build's interface check, to see what its refusals hide")
    ap.add_argument("--shrink", action="store_true", help="shrink every failure to a minimal diagram")
    ap.add_argument("--save", action="store_true", help="with --shrink: save the shrunk failures as regressions")
    ap.add_argument("--failures", metavar="FILE", help="write the failures as JSON")
    ap.add_argument("--keep", metavar="DIR", help="keep the generated C and build folders in DIR")
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    args = ap.parse_args(argv)
    if args.avoid_known:
        fuzz.AVOID |= fuzz.KNOWN_DEFECTS
    fuzz.AVOID |= set(args.avoid)
    fuzz.FEATURES -= set(args.without)
    if args.no_interface_check:
        fuzz.INTERFACE_CHECK = False

    t0 = time.perf_counter()
    loops = args.loops if "closed_loops" in fuzz.FEATURES else 0
    with Progress(args.n + loops, enabled=not args.quiet, unit="results") as progress:
        progress.start(f"checking {args.n} random diagrams on {args.jobs} worker process(es)")
        tally = {"done": 0, "failed": 0}

        def on_result(res) -> None:
            tally["done"] += 1
            if not res.ok:
                tally["failed"] += 1
                progress.done(f"{res.name}: {res.status.upper()}", important=True)
            else:
                progress.advance()
            if tally["done"] % args.batch == 0 or tally["done"] == args.n + loops:
                progress.done(f"{tally['done']} of {args.n + loops} checked, {tally['failed']} failed", steps=0)
            if tally["done"] == args.n and loops:
                progress.start(f"checking {loops} closed loops with plant-side lookups")
        summary = fuzz.run_campaign(args.n, seed=args.seed, steps=args.steps, max_blocks=args.max_blocks,
                                    batch_size=args.batch, processes=args.jobs, workdir=args.keep,
                                    keep=args.keep is not None, loops=args.loops, on_result=on_result)
    wall = time.perf_counter() - t0
    print(f"avoid: {', '.join(sorted(fuzz.AVOID)) or 'nothing'}; features: {', '.join(sorted(fuzz.FEATURES))}")
    print(f"wall {wall:.1f} s on {args.jobs} workers: {summary.diagrams / wall:.1f} diagrams/s, "
          f"{summary.steps / wall:,.0f} steps/s")
    if args.failures:
        Path(args.failures).write_text(json.dumps(
            [dict(dataclasses.asdict(f), defect=fuzz.known_defect(f)) for f in summary.failures],
            indent=1, default=str))
    if args.shrink:
        for res in summary.failures:
            if isinstance(res, fuzz.LoopResult):  # a closed loop: its recipe is already small
                if args.save:
                    print(f"saved {fuzz.save_loop_regression(res, f'found by benchmarks/differential.py --seed {args.seed}: {res.describe()}')}")
                continue
            if res.spec is None:
                continue
            strict = "strict (" in res.message
            cc = "clang" if "strict (clang" in res.message else "gcc"
            pred = fuzz.FailurePredicate(res.status, max(res.steps, 1), res.seed, processes=args.jobs, compiler=cc,
                                         strict=strict, message=fuzz.failure_signature(res))
            if not pred(res.spec):
                print(f"\n{res.name}: does not fail again on its own (with {cc}{' strict' if strict else ''})")
                continue
            small = fuzz.shrink(res.spec, pred)
            again = fuzz.check_spec(small, max(res.steps, 1), res.seed, compiler=cc, strict=strict)
            print(f"\n{res.name}: shrunk from {len(res.spec['blocks'])} to {len(small['blocks'])} blocks: "
                  f"{again.describe()}")
            print(json.dumps(small, sort_keys=True))
            if args.save:
                path = fuzz.save_regression(small, again, f"found by benchmarks/differential.py --seed {args.seed} "
                                            f"({res.name}): {again.describe()}", steps=max(res.steps, 1),
                                            compiler=cc, strict=strict)
                print(f"saved {path}")
    print(summary)
    return 1 if summary.failed else 0


if __name__ == "__main__":
    sys.exit(main())
