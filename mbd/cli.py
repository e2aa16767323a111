"""The ``mbd`` command line. It sits on top of everything and is the only place that brings the
packages together. Bad input prints one clear message and exits 2, without a traceback."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from mbd.errors import MbdError

EXIT_OK, EXIT_FAIL, EXIT_USAGE = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own exit code is 2 already; keep it terse
        self.print_usage(sys.stderr)
        print(f"mbd: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _cmd_sim(args: argparse.Namespace) -> int:
    from mbd.scenario import build_scenario, get_scenario, load_model_module, scenarios_of
    from mbd.simulate import Simulator

    module = load_model_module(args.module)
    available = scenarios_of(module)
    if args.list:
        width = max((len(n) for n in available), default=0)
        for name, sc in available.items():
            print(f"{name:<{width}}  {sc.t_end:g} s  {sc.description}")
        return EXIT_OK
    names = [args.scenario] if args.scenario else list(available)
    chosen = [get_scenario(module, n) for n in names]
    out = Path(args.out)
    for sc in chosen:
        t0 = time.perf_counter()
        sim = Simulator(build_scenario(module, sc), mode=args.mode, solver=args.solver, dt=sc.dt)
        for d in sim.program.diagnostics:
            print(f"note: {d.path}: {d.message}", file=sys.stderr)
        res = sim.run(sc.t_end)
        elapsed = time.perf_counter() - t0
        csv_path = res.to_csv(out / f"{sc.name}.csv")
        png_path = res.plot(out / f"{sc.name}.png", sc.plot, title=f"{module.__name__}: {sc.name} ({args.mode})")
        if args.npz:
            res.to_npz(out / f"{sc.name}.npz")
        print(f"{sc.name}: {len(res.time)} samples, {len(res.signals)} signals, {elapsed:.2f} s "
              f"-> {csv_path}, {png_path}")
    return EXIT_OK


def _cmd_codegen(args: argparse.Namespace) -> int:
    from codegen.package import check_ecu, generate_ecu, measure_ecu_sizes, summary_line
    from mbd.errors import ModelError
    from models.ecus import ECUS

    if args.ecu is not None and args.ecu not in ECUS:
        raise ModelError(f"unknown ECU {args.ecu!r}; the ECUs are: {', '.join(sorted(ECUS))}")
    names = [args.ecu] if args.ecu is not None else list(ECUS)
    out = Path(args.out)
    if args.check:
        stale = []
        for name in names:
            diffs = check_ecu(ECUS[name], out)
            if diffs:
                stale.append(name)
                print(f"{name}: stale, {len(diffs)} difference{'s' if len(diffs) != 1 else ''} in {out / name}")
                for d in diffs:
                    print(f"  {d}")
            else:
                print(f"{name}: up to date ({out / name})")
        if stale:
            print(f"mbd: generated code is stale for {', '.join(stale)}: run 'mbd codegen'", file=sys.stderr)
            return EXIT_FAIL
        return EXIT_OK
    for name in names:
        gen = generate_ecu(ECUS[name], out)
        print(summary_line(gen, measure_ecu_sizes(gen)))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="mbd", description="Model-based design for automotive control: simulate block "
                "diagrams in floating and bit-true fixed point.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sim = sub.add_parser("sim", help="simulate a model module's scenarios (MIL) and write CSV and PNG",
                         description="Simulate scenarios of a model module, e.g. "
                         "'mbd sim models.cruise_control --scenario hill_4deg'.")
    sim.add_argument("module", help="dotted model module, e.g. models.cruise_control")
    sim.add_argument("--scenario", help="scenario name (default: all)")
    sim.add_argument("--mode", choices=("float", "fixed"), default="float",
                     help="components in double (MIL-float) or in their fixed-point types (MIL-fixed)")
    sim.add_argument("--solver", choices=("rk4", "scipy"), default="rk4", help="continuous solver")
    sim.add_argument("--out", default="build/sim", help="output folder (default: build/sim)")
    sim.add_argument("--npz", action="store_true", help="also write <scenario>.npz")
    sim.add_argument("--list", action="store_true", help="list the scenarios and exit")
    sim.set_defaults(func=_cmd_sim)
    gen = sub.add_parser("codegen", help="generate the fixed-point C of every ECU (generated_c/<ecu>/)",
                         description="Generate the C of the ECUs of models/ecus.py: per component a .c/.h "
                         "pair, the scheduler, the target header and manifest.json, atomically.")
    gen.add_argument("--ecu", help="only this ECU (default: all)")
    gen.add_argument("--out", default="generated_c", help="output folder (default: generated_c)")
    gen.add_argument("--check", action="store_true",
                     help="regenerate into a temporary folder and exit 1 if the output in --out is stale")
    gen.set_defaults(func=_cmd_codegen)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    try:
        return args.func(args)
    except MbdError as e:
        print(f"mbd: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as e:  # an output folder that cannot be written, a full disk
        print(f"mbd: error: {e.filename or ''}: {e.strerror or e}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
