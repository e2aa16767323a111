"""The commands of the ``mbd`` command line (:mod:`vmodel.cli` parses, this runs): ``sim``,
``sil``, ``codegen`` and ``verify``. :func:`run` reads the configuration, applies the command-line
overrides, puts the project folder on ``sys.path`` and runs the command; a command returns the exit
status and raises ``MbdError`` on bad input (the command line prints it and exits 2)."""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from mbd.errors import CodegenError, ModelError, SimulationError
from mbd.files import check_creatable, check_replaceable, recover
from mbd.scenario import build_scenario, get_scenario, load_model_module, scenarios_of
from mbd.simulate import SimResult, Simulator
from vmodel.cli import EXIT_FAIL, EXIT_OK
from vmodel.config import Config, add_project_to_path, load_config, load_ecu_map

# codegen, sil and the V layer are imported by the commands that use them: `mbd sim` needs none of
# them, and importing them all costs it a third of a second (issue 11: `mbd sim` in seconds)


def _run_scenario(sim, module, sc):
    """``sim.run(sc.t_end)``, a SimulationError naming the model module and the scenario."""
    try:
        return sim.run(sc.t_end)
    except SimulationError as e:
        raise SimulationError(f"{module.__name__}: scenario {sc.name!r}: {e}") from None


def _warn_non_finite(res, what: str) -> None:
    """A signal that became infinite or NaN is plotted where it is finite; say so, once per
    signal, with the first time (the run itself succeeded: no error)."""
    for name, (t, kind) in res.non_finite().items():
        print(f"warning: {what}: signal {name!r} is {kind} from t = {t:g} s on (first non-finite sample); "
              "the plot marks its non-finite samples at the axis edge", file=sys.stderr)


def _shown(path: Path) -> Path:
    """A configured folder as the user would type it: relative to the working directory when it
    is inside it (``generated_c``), else absolute."""
    try:
        return path.relative_to(Path.cwd().absolute())
    except ValueError:
        return path


def _model_module(args: argparse.Namespace) -> str:
    """The model module named on the command line, else the one of ``[tool.mbd] models``."""
    if args.module:
        return args.module
    models = args.config.models
    if len(models) == 1:
        return models[0]
    where = args.config.file or "the configuration"
    raise ModelError(f"name a model module (e.g. models.cruise_control): {where} lists "
                     + (f"{len(models)} in [tool.mbd] models: {', '.join(models)}" if models else
                        "none in [tool.mbd] models"))


def _cmd_sim(args: argparse.Namespace) -> int:
    module = load_model_module(_model_module(args))
    available = scenarios_of(module)
    if args.list:
        width = max((len(n) for n in available), default=0)
        for name, sc in available.items():
            print(f"{name:<{width}}  {sc.t_end:g} s  {sc.description}")
        return EXIT_OK
    names = [args.scenario] if args.scenario else list(available)
    chosen = [get_scenario(module, n) for n in names]
    out = Path(args.out) if args.out is not None else _shown(args.config.sim_out)
    check_creatable(out)          # before the first simulation, not after it
    for sc in chosen:
        t0 = time.perf_counter()
        sim = Simulator(build_scenario(module, sc), mode=args.mode, solver=args.solver, dt=sc.dt)
        for d in sim.program.diagnostics:
            print(f"note: {d.path}: {d.message}", file=sys.stderr)
        res = _run_scenario(sim, module, sc)
        elapsed = time.perf_counter() - t0
        _warn_non_finite(res, f"{module.__name__}: {sc.name}")
        csv_path = res.to_csv(out / f"{sc.name}.csv")
        png_path = out / f"{sc.name}.png"
        res.plot(png_path, sc.plot, title=f"{module.__name__}: {sc.name} ({args.mode})")
        if args.npz:
            res.to_npz(out / f"{sc.name}.npz")
        print(f"{sc.name}: {len(res.time)} samples, {len(res.signals)} signals, {elapsed:.2f} s "
              f"-> {csv_path}, {png_path}")
    return EXIT_OK


def _cmd_codegen(args: argparse.Namespace) -> int:
    from codegen.package import MANIFEST, check_ecu, generate_ecu, measure_ecu_sizes, summary_line
    from vmodel.requirements import load_traces

    config: Config = args.config
    ECUS = load_ecu_map(config.ecus)
    if args.ecu is not None and args.ecu not in ECUS:
        raise ModelError(f"unknown ECU {args.ecu!r}; the ECUs are: {', '.join(sorted(ECUS))}")
    names = [args.ecu] if args.ecu is not None else list(ECUS)
    out = Path(args.out) if args.out is not None else _shown(config.generated)
    for name in names:
        # a swap an earlier run was killed in: put the folder back before reading or replacing it
        note = recover(out / name)
        if note:
            print(f"note: {note}", file=sys.stderr)
        if not args.check:     # every ECU's folder, before the first one is generated
            check_replaceable(out / name, CodegenError, marker=MANIFEST)
    traces = load_traces(args.requirements if args.requirements is not None else _shown(config.requirements))
    if args.check:
        stale = []
        for name in names:
            diffs = check_ecu(ECUS[name], out, traces=traces)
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
        gen = generate_ecu(ECUS[name], out, traces=traces)
        for d in gen.diagnostics:
            print(f"note: {d.path}: {d.message}", file=sys.stderr)
        print(summary_line(gen, measure_ecu_sizes(gen)))
    return EXIT_OK


def _sanitized_sil(config: Config, module: str, scenario: str, t_end: float, dt, accelerated: bool):
    """Run one SIL scenario in a subprocess with the sanitizer runtimes preloaded (it imports
    the library and the project's modules from this process's ``sys.path``)."""
    from sil.build import run_in_sanitized_subprocess

    with tempfile.TemporaryDirectory(prefix="mbd-sil-san-") as tmp:
        out = Path(tmp) / "run.npz"
        script = (
            "import sys, numpy as np\n"
            "from pathlib import Path\n"
            "from mbd.scenario import load_model_module, get_scenario\n"
            "from sil import harness\n"
            "from vmodel.config import load_ecu_map\n"
            f"m = load_model_module({module!r}); sc = get_scenario(m, {scenario!r})\n"
            f"r = harness.run(sc.build(), {t_end!r}, {'sil-accelerated' if accelerated else 'sil'!r}, "
            f"dt={dt!r}, variant='sanitize', ecus=load_ecu_map({config.ecus!r}), "
            f"generated=Path({str(config.generated)!r}), cache_dir=Path({str(config.build_cache)!r}))\n"
            f"np.savez({str(out)!r}, time=r.time, **{{'s/' + n: r.stored[n] for n in r.names}}, "
            f"**{{'r/' + n: r.signals[n] for n in r.names}})\n")
        run_in_sanitized_subprocess(script)
        with np.load(out) as z:
            names = [k[2:] for k in z.files if k.startswith("r/")]
            return z["time"].copy(), {n: z["r/" + n].copy() for n in names}, {n: z["s/" + n].copy() for n in names}


def _check_outputs(out: Path | None, cache: Path, *, coverage: bool = False, scratch: bool = False,
                   replaceable_marker: str | None = None) -> None:
    """Every folder a command will write, checked before it starts: ``out`` (replaced whole when
    ``replaceable_marker`` is given, else written into), the SIL build cache ``cache``, and the
    system's scratch folder when coverage reports or sanitized runs are made there."""
    if out is not None:
        if replaceable_marker is not None:
            check_replaceable(out, marker=replaceable_marker)
        else:
            check_creatable(out)
    check_creatable(cache, what="SIL build cache (build/sil-cache, or $MBD_SIL_CACHE)")
    if coverage or scratch:
        check_creatable(Path(tempfile.gettempdir()), what="scratch folder (TMPDIR)")


def _cmd_sil(args: argparse.Namespace) -> int:
    from sil import harness
    from sil.baseline import check_baseline, save_baseline
    from sil.build import build_component, coverage_report
    from sil.compare import compare_bitexact, compare_tolerance, reader_tolerances

    config: Config = args.config
    module_name = _model_module(args)
    module = load_model_module(module_name)
    ecus = load_ecu_map(config.ecus)   # before the first run: a broken ECU map is bad input
    names = [args.scenario] if args.scenario else list(scenarios_of(module))
    out = Path(args.out) if args.out is not None else _shown(config.sil_out)
    cache = config.build_cache
    _check_outputs(out, cache, coverage=args.build == "coverage", scratch=args.build == "sanitize")
    variant = args.build
    impl = "sil-accelerated" if args.accelerated else "sil"
    failed = False
    built_for_coverage = []
    for name in names:
        sc = get_scenario(module, name)
        t0 = time.perf_counter()
        fixed_sim = Simulator(build_scenario(module, sc), mode="fixed", dt=sc.dt)
        mil_fixed = _run_scenario(fixed_sim, module, sc)
        mil_float = _run_scenario(Simulator(build_scenario(module, sc), mode="float", dt=sc.dt), module, sc)
        model = build_scenario(module, sc)
        if variant == "sanitize":
            # build in this process (the child only loads from the cache), run under the sanitizers
            for where in harness.find_placements(model, ecus, config.generated).values():
                build_component(where.ecu_dir, where.name, "sanitize", cache)
            t, real, stored = _sanitized_sil(config, module_name, name, sc.t_end, sc.dt, args.accelerated)
            sil = SimResult(t, real, stored, dict(mil_fixed.units), dict(mil_fixed.types), impl, {}, model.name)
        else:
            sil = harness.run(model, sc.t_end, impl, dt=sc.dt, variant=variant, generated=config.generated,
                              cache_dir=cache, ecus=ecus)
            if variant == "coverage":
                built_for_coverage = [build_component(w.ecu_dir, w.name, "coverage", cache)
                                      for w in harness.find_placements(model, ecus, config.generated).values()]
        exact = compare_bitexact(mil_fixed, sil, names=("MIL-fixed", impl.upper()))
        tol = compare_tolerance(mil_float, sil, reader_tolerances(fixed_sim.program, sil),
                                names=("MIL-float", impl.upper()))
        print(f"== {name} ({sc.t_end:g} s, {variant} build, {time.perf_counter() - t0:.2f} s)")
        print(exact.table())
        print(tol.table())
        failed |= not (exact.ok and tol.ok)
        _warn_non_finite(sil, f"{module.__name__}: {name} ({impl})")
        sil.to_csv(out / f"{name}.csv")
        sil.plot(out / f"{name}.png", sc.plot, title=f"{module.__name__}: {name} ({impl})")
        if args.update_baseline:
            print(f"baseline written: {save_baseline(sil, module_name, name, config.baselines)}")
        elif args.check_baseline:
            cmp = check_baseline(sil, module_name, name, config.baselines)
            print(cmp.table())
            failed |= not cmp.ok
    if built_for_coverage:
        cov_dir = (out / "coverage").resolve()
        cov_dir.mkdir(parents=True, exist_ok=True)
        for b in built_for_coverage:
            cov = coverage_report(b, cov_dir)
            print(f"coverage of {b.component}: statements {cov.statements_pct:.1f} %, "
                  f"branches {cov.branches_pct:.1f} % -> {cov_dir}")
    return EXIT_FAIL if failed else EXIT_OK


def _cmd_verify(args: argparse.Namespace) -> int:
    from vmodel.report import REPORT_MARKER, render_verdict_table, write_report
    from vmodel.verify import Options, progress_to_stderr, verify

    config: Config = args.config
    out = Path(args.out) if args.out is not None else _shown(config.report_out)
    requirements = Path(args.requirements) if args.requirements is not None else _shown(config.requirements)
    generated = Path(args.generated) if args.generated is not None else _shown(config.generated)
    # before the run, not after it: minutes of work must not end in "cannot write there"
    _check_outputs(out, config.build_cache, coverage=not args.no_coverage, replaceable_marker=REPORT_MARKER)

    opts = Options(features=tuple(dict.fromkeys(args.feature or ())), ecus=tuple(dict.fromkeys(args.ecu or ())),
                   requirements_dir=requirements, generated_dir=generated,
                   report_dir=out, coverage=not args.no_coverage,
                   progress=None if args.quiet else progress_to_stderr,
                   ecu_map=load_ecu_map(config.ecus), cache_dir=config.build_cache)
    report = verify(opts)
    t0 = time.perf_counter()
    try:
        files = write_report(report, out, root=Path.cwd())
    finally:
        for m in report.components:       # the coverage scratch folders, copied into the report
            if m.coverage_dir:
                shutil.rmtree(Path(m.coverage_dir).parent, ignore_errors=True)
    report.timings["report"] = time.perf_counter() - t0
    for note in report.notes:
        print(f"note: {note}", file=sys.stderr)
    print(render_verdict_table(report))
    print(f"report: {files.index_html}, {files.report_md}; JUnit XML: {files.junit_xml}")
    stale = [e for e, d in report.codegen.items() if d]
    if stale:
        print(f"generated code is stale for {', '.join(stale)}: run 'mbd codegen'")
    print(f"mbd verify: {'PASS' if report.ok else 'FAIL'} in {report.timings.get('total', 0.0):.1f} s")
    return EXIT_OK if report.ok else EXIT_FAIL


def _config(args: argparse.Namespace) -> Config:
    """The project's configuration (``--project``, else found from the working directory) with
    the command line's overrides applied."""
    start = None
    if args.project is not None:
        start = Path(args.project)
        if start.name == "pyproject.toml" or start.is_file():
            start = start.parent
        if not start.is_dir():
            raise ModelError(f"--project {args.project}: no such folder")
    config = load_config(start)
    return config.with_overrides(ecus=args.ecus, baselines=args.baselines, build_cache=args.build_cache)



#: the command of each subcommand name (``set_defaults(run=...)`` of :func:`vmodel.cli.build_parser`)
COMMANDS = {"sim": _cmd_sim, "sil": _cmd_sil, "codegen": _cmd_codegen, "verify": _cmd_verify}


def run(args: argparse.Namespace) -> int:
    """Run the parsed command line ``args``: its configuration, then its command."""
    args.config = _config(args)
    add_project_to_path(args.config, sys.path)
    return COMMANDS[args.run](args)
