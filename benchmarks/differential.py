"""Randomized differential testing of the whole toolchain, from the command line.

Draws ``--n`` random valid controller diagrams from ``--seed`` (``sil.fuzz``), generates their C,
builds it with UBSan (gcc and clang, batches of ``--batch`` components per translation unit) and
steps C and MIL-fixed side by side for ``--steps`` base ticks with random inputs, requiring bit-exact
agreement of every output and state and no sanitizer report. Prints how many diagrams, blocks and
steps were checked, the mismatches, sanitizer reports and refused draws, the wall time and the
throughput, and each failure's first divergence; exits 1 on any failure.

``--shrink`` reduces every failure to a minimal diagram (one build per chunk of candidates) and
prints it; ``--save`` also keeps it under ``tests/sil/regressions/`` as a strict-xfail replay
(edit its ``reason`` to name the bug). ``--no-avoid`` stops the generator from steering around the
known open bugs listed in ``sil.fuzz.AVOID``.

Usage: ``python benchmarks/differential.py --n 5000 [--seed S] [--steps N] [--jobs J] [--shrink --save]``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sil import fuzz  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=5000, help="diagrams to check (default 5000)")
    ap.add_argument("--seed", type=int, default=20261213)
    ap.add_argument("--steps", type=int, default=500, help="base ticks per diagram (default 500)")
    ap.add_argument("--max-blocks", type=int, default=16)
    ap.add_argument("--batch", type=int, default=20, help="components per translation unit")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2, help="worker processes")
    ap.add_argument("--shrink", action="store_true", help="shrink every failure to a minimal diagram")
    ap.add_argument("--save", action="store_true", help="with --shrink: save the shrunk failures as regressions")
    ap.add_argument("--no-avoid", action="store_true", help="do not steer around the known open bugs")
    ap.add_argument("--keep", metavar="DIR", help="keep the generated C and build folders in DIR")
    args = ap.parse_args(argv)
    if args.no_avoid:
        fuzz.AVOID.clear()

    t0 = time.perf_counter()
    summary = fuzz.run_campaign(args.n, seed=args.seed, steps=args.steps, max_blocks=args.max_blocks,
                                batch_size=args.batch, processes=args.jobs, workdir=args.keep,
                                keep=args.keep is not None)
    wall = time.perf_counter() - t0
    print(summary)
    print(f"wall {wall:.1f} s on {args.jobs} workers: {summary.diagrams / wall:.1f} diagrams/s, "
          f"{summary.steps / wall:,.0f} steps/s, {summary.compared / wall:,.0f} values/s")
    print("blocks drawn: " + ", ".join(f"{k} {v}" for k, v in sorted(summary.kinds.items(), key=lambda kv: -kv[1])))
    if args.shrink:
        for res in summary.failures:
            if res.spec is None:
                continue
            pred = fuzz.FailurePredicate(res.status, max(res.steps, 1), res.seed, processes=args.jobs)
            small = fuzz.shrink(res.spec, pred)
            again = fuzz.check_spec(small, max(res.steps, 1), res.seed)
            print(f"\n{res.name}: shrunk from {len(res.spec['blocks'])} to {len(small['blocks'])} blocks: "
                  f"{again.describe()}")
            print(json.dumps(small, sort_keys=True))
            if args.save:
                path = fuzz.save_regression(small, again, f"found by benchmarks/differential.py --seed {args.seed} "
                                            f"({res.name}): {again.describe()}", steps=max(res.steps, 1))
                print(f"saved {path}")
    return 1 if summary.failed else 0


if __name__ == "__main__":
    sys.exit(main())
