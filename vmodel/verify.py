"""``mbd verify``: the whole V for every feature and ECU, and the evidence for every requirement.

Like :mod:`vmodel.cli` this sits on top of everything (it is the only module of ``mbd`` besides the
command line that imports ``codegen``, ``sil`` and ``models``). For the selected features
(``requirements/<feature>.yaml``) and ECUs (``models/ecus.py``), in this order:

1. load and validate every requirement file against its model (bad input: ``MbdError``, exit 2);
2. ``codegen --check``: regenerate every ECU (with the requirement IDs in the traceability
   comments) and compare it byte for byte with ``generated_c/``;
3. per scenario of the feature's model: a MIL-float and a MIL-fixed run; if the scenario has a
   component on a selected ECU, a SIL run (the generated C built with cffi, from the build cache);
4. back-to-back: MIL-fixed against SIL bit for bit, MIL-float against SIL within the type-derived
   tolerance (``sil.compare``);
5. every assessment of every requirement in each of its modes, on those very traces; frequency
   margins on the model's loop linearized at the scenario's operating point; code properties on
   the generated C;
6. code metrics per component: lines, ROM/RAM on the ECU's compiler, and statement and branch
   coverage of a coverage build run through every scenario.

The result is a :class:`vmodel.verdicts.VerifyReport`; :func:`vmodel.report.write_report` renders it.
"""
from __future__ import annotations

import datetime as _dt
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from mbd.errors import MbdError, SimulationError, VerificationError
from vmodel.requirements import (CODE_ASSESSMENTS, EQUIVALENCE_ASSESSMENTS, RequirementSet,
                              Verification, component_instances_of, discover, load_feature, load_traces)
from vmodel.verdicts import (ERROR, FAIL, PASS, CodeLocation, ComparisonSummary, ComponentMetrics,
                          Evidence, FeatureReport, RequirementRecord, ScenarioRun, VerifyReport)

ROOT = Path(__file__).resolve().parents[1]
#: the simulator's mode name of each MIL mode
_SIM_MODE = {"mil-float": "float", "mil-fixed": "fixed"}
_LABEL = {"mil-float": "MIL-float", "mil-fixed": "MIL-fixed", "sil": "SIL"}


@dataclass
class Options:
    """What to verify and where. Empty ``features`` / ``ecus``: all of them."""

    features: tuple[str, ...] = ()
    ecus: tuple[str, ...] = ()
    requirements_dir: Path = Path("requirements")
    generated_dir: Path = Path("generated_c")
    report_dir: Path | None = Path("build/report")
    coverage: bool = True
    plots: bool = True
    #: receives one line per finished step (the command line prints them to stderr)
    progress: Callable[[str], None] | None = None


@dataclass
class _Placed:
    """A component of a scenario on a selected ECU (which, and where its C is: ``_Context.components``)."""

    instance: str          # its path below the scenario diagram's root, e.g. "cruise_ctrl"
    component: str         # its name, which is its C name


@dataclass
class _Context:
    opts: Options
    report: VerifyReport
    ecus: dict                                     # selected ECUs, by name
    components: dict[str, tuple[str, Path]] = field(default_factory=dict)   # component -> (ecu, ecu dir)
    runs: dict[tuple[str, str], dict] = field(default_factory=dict)       # (feature, scenario) -> mode -> SimResult
    comparisons: dict[tuple[str, str], dict] = field(default_factory=dict)
    #: (feature, scenario) -> True when the scenario's diagram holds no component at all
    component_free: dict[tuple[str, str], bool] = field(default_factory=dict)
    #: (feature, scenario) -> its components on selected ECUs, found once when it is run
    placed: dict[tuple[str, str], list[_Placed]] = field(default_factory=dict)
    memory: dict[str, object] = field(default_factory=dict)
    floats: dict[str, list[str]] = field(default_factory=dict)
    started: float = field(default_factory=time.perf_counter)

    def say(self, text: str) -> None:
        if self.opts.progress is not None:
            self.opts.progress(f"[{time.perf_counter() - self.started:6.1f} s] {text}")

    def timed(self, stage: str, seconds: float) -> None:
        self.report.timings[stage] = self.report.timings.get(stage, 0.0) + seconds


def _relative(path: Path) -> str:
    for base in (Path.cwd(), ROOT):
        try:
            return Path(path).resolve().relative_to(base.resolve()).as_posix()
        except ValueError:
            continue
    return str(path)


# ===================================================================== selection
def _select_features(opts: Options) -> list[RequirementSet]:
    files = discover(opts.requirements_dir)
    if not files:
        raise VerificationError(f"no requirement files in {_relative(opts.requirements_dir)}")
    by_name = {f.stem: f for f in files}
    for name in opts.features:
        if name not in by_name:
            raise VerificationError(f"unknown feature {name!r}; the features are {', '.join(sorted(by_name))} "
                                    f"({_relative(opts.requirements_dir)}/*.yaml)")
    chosen = [by_name[n] for n in dict.fromkeys(opts.features)] if opts.features else files
    sets = [load_feature(f) for f in chosen]
    for f, rs in zip(chosen, sets):
        if rs.feature != f.stem:
            raise VerificationError(f"{rs.file}: 'feature: {rs.feature}' must match the file name ({f.stem})")
    return sets


def _select_ecus(opts: Options) -> dict:
    from mbd.scenario import load_ecu_map

    ECUS = load_ecu_map()

    for name in opts.ecus:
        if name not in ECUS:
            raise VerificationError(f"unknown ECU {name!r}; the ECUs are {', '.join(sorted(ECUS))} (models/ecus.py)")
    return {n: ECUS[n] for n in dict.fromkeys(opts.ecus or ECUS)}


# ===================================================================== 2. codegen --check
def _codegen_check(ctx: _Context, traces: dict[str, tuple[str, ...]]) -> None:
    from codegen.package import check_ecu
    from mbd.files import recover
    from mbd.scenario import call_user_code

    for name, ecu in ctx.ecus.items():
        t0 = time.perf_counter()
        # a swap of the folder that a kill cut short is put right first (mbd.files.recover)
        note = recover(Path(ctx.opts.generated_dir) / name)
        if note:
            ctx.report.notes.append(note)
        diffs = check_ecu(ecu, ctx.opts.generated_dir, traces=traces)
        ctx.report.codegen[name] = diffs
        ctx.timed("codegen --check", time.perf_counter() - t0)
        ctx.say(f"codegen --check {name}: " + ("up to date" if not diffs else f"STALE ({len(diffs)} differences)"))
        for entry in ecu.components:
            comp = call_user_code(entry.build, f"ECU {name!r}: building a component")
            ctx.components[comp.name] = (name, Path(ctx.opts.generated_dir) / name)


# ===================================================================== 3-4. runs, back-to-back
def _placements(ctx: _Context, model) -> list[_Placed]:
    """The components of ``model`` that a selected ECU runs."""
    return [_Placed(inst, comp) for inst, comp in component_instances_of(model).items() if comp in ctx.components]


def _run_scenarios(ctx: _Context, rs: RequirementSet, feature: FeatureReport) -> None:
    from mbd.scenario import build_scenario, load_model_module, scenarios_of
    from mbd.simulate import Simulator
    from sil import harness
    from sil.compare import compare_bitexact, compare_tolerance, reader_tolerances

    module = load_model_module(rs.model)
    for name, sc in scenarios_of(module).items():
        runs: dict[str, object] = {}
        run = ScenarioRun(name, sc.description, sc.t_end, ())
        feature.scenarios.append(run)
        programs = {}
        for mode, sim_mode in _SIM_MODE.items():
            t0 = time.perf_counter()
            sim = Simulator(build_scenario(module, sc), mode=sim_mode, dt=sc.dt)
            programs[mode] = sim.program
            try:
                runs[mode] = sim.run(sc.t_end)
            except SimulationError as e:      # e.g. a t_end whose log would not fit: bad input
                raise SimulationError(f"{rs.model}: scenario {name!r}: {e}") from None
            for signal, (t, kind) in runs[mode].non_finite().items():
                # not an error (an assessment on it fails), but worth saying where it started
                ctx.report.notes.append(f"{rs.feature}/{name} {_LABEL[mode]}: signal {signal!r} is {kind} from "
                                        f"t = {t:g} s on")
            ctx.timed("MIL", time.perf_counter() - t0)
            ctx.say(f"{rs.feature}/{name}: {_LABEL[mode]} {sc.t_end:g} s simulated")
        model = build_scenario(module, sc)
        placed = ctx.placed[(rs.feature, name)] = _placements(ctx, model)
        ctx.component_free[(rs.feature, name)] = not model.components()
        if placed:
            t0 = time.perf_counter()
            try:
                runs["sil"] = harness.run(model, sc.t_end, "sil", dt=sc.dt, generated=Path(ctx.opts.generated_dir))
            except MbdError as e:
                run.error = f"SIL: {e}"
                ctx.say(f"{rs.feature}/{name}: SIL FAILED: {e}")
            else:
                ctx.say(f"{rs.feature}/{name}: SIL (C of {', '.join(p.component for p in placed)}) run")
            ctx.timed("SIL", time.perf_counter() - t0)
        run.modes = tuple(runs)
        ctx.runs[(rs.feature, name)] = runs
        cmps = {}
        if "sil" in runs:
            exact = compare_bitexact(runs["mil-fixed"], runs["sil"], names=("MIL-fixed", "SIL"))
            tolerances = reader_tolerances(programs["mil-fixed"], runs["sil"])
            tol = compare_tolerance(runs["mil-float"], runs["sil"], tolerances, names=("MIL-float", "SIL"))
            cmps = {"bit_exact": exact, "tolerance": tol, "tolerances": tolerances}
            for c in (exact, tol):
                run.comparisons.append(ComparisonSummary(c.kind, c.reference, c.candidate, c.ok, c.table()))
        ctx.comparisons[(rs.feature, name)] = cmps
        if ctx.opts.plots:
            run.overlay = _overlay(runs, cmps.get("tolerances"), list(sc.plot) if sc.plot else None,
                                   f"{rs.feature}: {name}")


def _overlay(runs: dict, tolerances: dict | None, signals: list[str] | None, title: str) -> bytes:
    """The runs on top of each other, and below them, for every signal where SIL and MIL-float
    differ, that difference as a fraction of its tolerance (identical traces hide each other;
    within +-1 is within tolerance, whatever the signal's scale)."""
    from vmodel.report import overlay_plot

    series = {_LABEL[m]: (r.time, r.signals) for m, r in runs.items()}
    first = next(iter(runs.values()))
    signals = signals or first.names
    units = dict(first.units)
    shown = list(signals)
    if "sil" in runs and tolerances:
        sil, flt = runs["sil"], runs["mil-float"]
        ratios, plus, minus = {}, {}, {}
        for n in signals:
            d = sil.signals[n] - flt.signals[n]
            if np.any(d != 0):
                key = f"\u0394{n} / tol"      # shown as an axis label: short
                bound = np.maximum(tolerances[n][0], tolerances[n][1] * np.abs(flt.signals[n]))
                with np.errstate(divide="ignore", invalid="ignore"):
                    ratios[key] = np.where(bound > 0, d / bound, np.sign(d) * np.inf)
                plus[key], minus[key] = np.ones_like(d), -np.ones_like(d)
                units[key] = ""
                shown.append(key)
        series["(SIL - MIL-float) / tolerance"] = (sil.time, ratios)
        series["tolerance"] = (sil.time, plus)
        series["-tolerance"] = (sil.time, minus)
    band = {"color": "0.45", "linestyle": "--", "linewidth": 1.0}
    return overlay_plot(series, shown, title, units=units,
                        styles={"(SIL - MIL-float) / tolerance": {"color": "tab:red", "linewidth": 1.0},
                                "tolerance": band, "-tolerance": {**band, "label": "_nolegend_"}})


# ===================================================================== 5. assessments
def _env(result) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    return result.time, dict(result.signals)


def _evidence(v: Verification, rid: str, mode: str, outcome, scenario: str | None) -> Evidence:
    vacuous = getattr(outcome, "vacuous", False)
    verdict = PASS if outcome.passed and not vacuous else FAIL
    detail = outcome.detail
    margin = outcome.margin
    if vacuous:
        detail = f"{detail} (the scenario never exercised the requirement)"
    if vacuous or detail.startswith("inconclusive"):
        margin = None                     # no margin to speak of: nothing was shown either way
    measured = outcome.measured
    if measured is not None and not math.isfinite(measured) and math.isnan(measured):
        measured = None
    return Evidence(rid, mode, verdict, v.assessment, detail, scenario, measured, outcome.unit, margin,
                    outcome.worst_time)


def _scenario_evidence(ctx: _Context, rs: RequirementSet, rid: str, v: Verification) -> list[Evidence]:
    from vmodel import assessments as A

    out = []
    runs = ctx.runs.get((rs.feature, v.scenario), {})
    for mode in v.modes:
        if mode not in runs:
            if mode == "sil":
                why = _no_sil_reason(ctx, rs.feature, v.scenario)
                if why is not None:
                    out.append(Evidence(rid, mode, ERROR, v.assessment, why, v.scenario))
                # else: its components are on ECUs this run does not select: no evidence here
            continue
        result = runs[mode]
        t, env = _env(result)
        try:
            if v.assessment == "always":
                o = A.assess_always(t, v.expr, env, v.window, unit=_unit_of(v.expr, result.units))
            elif v.assessment == "eventually":
                o = A.assess_eventually(t, v.expr, env, v.window, unit=_unit_of(v.expr, result.units))
            elif v.assessment == "trigger_response":
                o = A.assess_trigger_response(t, v.trigger, v.response, env, v.within, v.hold, v.window,
                                              unit=_unit_of(v.response, result.units))
            else:  # step
                # with a reference, the step goes to its final value (the set speed), not to
                # wherever the response happens to end: a response settling off target must fail
                reference = float(env[v.reference][-1]) if v.reference else None
                o = A.assess_step(t, env[v.signal], v.at, v.metric, minimum=v.minimum, maximum=v.maximum,
                                  reference=reference, unit=result.units.get(v.signal) or "",
                                  settling_band=v.band, rise_limits=v.rise,
                                  **({"y_final": reference} if reference is not None else {}))
        except MbdError as e:
            out.append(Evidence(rid, mode, ERROR, v.assessment, str(e), v.scenario))
            continue
        ev = _evidence(v, rid, mode, o, v.scenario)
        if v.assessment == "trigger_response":
            ev.measured_unit = "s"                    # the longest response delay
        if ctx.opts.plots:
            ev.plot = _evidence_plot(v, rid, mode, t, env, result.units, o)
        out.append(ev)
    return out


def _unit_of(expr, units) -> str:
    """The unit of a condition's robustness: that of the signals it compares, when they agree
    (``abs(v - v_ref) < 1`` is in m/s); empty when they differ or have none."""
    found = {units.get(n) or "" for n in expr.names}
    unit = found.pop() if len(found) == 1 else ""
    return "" if unit == "1" else unit            # "1": dimensionless (a throttle fraction)


def _evidence_plot(v: Verification, rid: str, mode: str, t, env, units, outcome) -> bytes:
    """What the assessment read: the robustness of its condition over time (0 is the boundary
    of violation; for a trigger-response the response's, the worst trigger event marked), or for a
    step metric the signal and its reference."""
    from vmodel.report import evidence_plot

    bounds: list[float] = []
    spans: list[tuple[float, float, str]] = []
    if v.assessment == "step":
        traces = {n: env[n] for n in (v.signal, v.reference) if n}
        unit = units.get(v.signal) or ""
        y = env[v.signal]
        before = t <= v.at
        y0 = float(y[before][-1]) if before.any() else float(y[0])
        target = float(env[v.reference][-1]) if v.reference else float(y[-1])
        step = abs(target - y0)
        if v.metric == "settling_time":
            bounds = [target - v.band * step, target + v.band * step]
        elif v.metric == "overshoot" and v.maximum is not None:
            bounds = [target + np.sign(target - y0) * v.maximum / 100.0 * step]
    else:
        cond = v.response if v.assessment == "trigger_response" else v.expr
        # (the trigger's own robustness is in its own units; the worst point marks its event)
        traces = {f"margin of {cond}": cond.robustness(env, t)}
        bounds = [0.0]
        if v.assessment == "trigger_response" and outcome.worst_time is not None:
            from vmodel.assessments import trigger_response_events

            t0 = outcome.worst_time
            spans = [(t0, t0 + v.within, f"response due (worst trigger at {t0:g} s, {v.within:g} s)")]
            events = trigger_response_events(t, v.trigger, v.response, env, v.within, v.hold, v.window)
            k = int(np.argmin(np.abs(events.times - t0)))
            if np.isfinite(events.delays[k]):
                start = t0 + float(events.delays[k])
                spans.append((start, start + v.hold, f"answered at {start:g} s, held {v.hold:g} s"))
        unit = next((units.get(n) or "" for n in sorted(cond.names) if units.get(n)), "")
    where = f" {v.scenario}" if v.scenario else ""
    return evidence_plot(t, traces, f"{rid} [{_LABEL.get(mode, mode)}]{where}: {v.assessment}", window=v.window,
                         worst_time=outcome.worst_time, bounds=bounds, unit=unit, spans=spans,
                         passed=outcome.passed and not getattr(outcome, "vacuous", False))


def _margin_evidence(ctx: _Context, rs: RequirementSet, rid: str, v: Verification) -> list[Evidence]:
    from vmodel import assessments as A
    from mbd.scenario import load_model_module, loops_of

    result = ctx.runs[(rs.feature, v.scenario)]["mil-float"]
    k = int(np.argmin(np.abs(result.time - v.at)))
    op = {n: float(result.signals[n][k]) for n in result.names}
    try:
        loop = loops_of(load_model_module(rs.model))[v.loop].build(op)
        o = A.assess_margin(loop, v.metric, minimum=v.minimum, maximum=v.maximum)
    except MbdError as e:
        return [Evidence(rid, "model", ERROR, v.assessment, str(e), v.scenario)]
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # the model's own loop function failed (or called sys.exit)
        from mbd.scenario import raised

        return [Evidence(rid, "model", ERROR, v.assessment, f"loop {v.loop!r}: {raised(e)}", v.scenario)]
    # the operating point names the evidence: one loop is checked at several
    ev = _evidence(v, rid, "model", o, f"{v.scenario} at {v.at:g} s")
    point = ", ".join(f"{n} = {x:.4g}" for n, x in op.items())
    ev.detail = f"{ev.detail} (linearized at t = {result.time[k]:g} s of MIL-float: {point})"
    return [ev]


def _equivalence_evidence(ctx: _Context, rs: RequirementSet, rid: str, v: Verification) -> list[Evidence]:
    from sil.compare import tolerance_margin

    out = []
    for name in v.scenarios:
        runs = ctx.runs.get((rs.feature, name), {})
        cmps = ctx.comparisons.get((rs.feature, name), {})
        if "sil" not in runs:
            why = _no_sil_reason(ctx, rs.feature, name)
            if why is not None:
                out.append(Evidence(rid, "sil", ERROR, v.assessment, why, name))
            continue
        if v.assessment == "bit_exact":
            c = cmps["bit_exact"]
            # how many stored values differ (0: bit for bit), by the comparison's own rule (a double
            # by its bit pattern, so identical NaNs do not count), and the first difference
            a = runs["mil-fixed"]
            differ = sum(s.differing for s in c.signals)
            total = sum(len(a.stored[n]) for n in a.names)
            detail = (f"all {total} stored values of {', '.join(a.names)} equal" if c.ok else
                      f"{differ} of {total} stored values differ; first divergence: {c.first_divergence}")
            out.append(Evidence(rid, "sil", PASS if c.ok else FAIL, v.assessment, detail, name, float(differ),
                                "values", -float(differ), c.first_divergence.time if c.first_divergence else None))
        else:
            c = cmps["tolerance"]
            m = tolerance_margin(runs["mil-float"], runs["sil"], cmps["tolerances"])
            largest = max(c.signals, key=lambda s: s.max_error_lsb or 0.0)
            detail = (f"closest to the tolerance: {m.signal} at t = {m.time:g} s, |MIL-float - SIL| = "
                      f"{m.error / m.lsb:.4g} of {m.bound / m.lsb:.4g} LSB allowed; largest error "
                      f"{largest.name} {largest.max_error_lsb or 0:.1f} LSB"
                      + ("" if c.ok else f"; first violation: {c.first_divergence}"))
            out.append(Evidence(rid, "sil", PASS if c.ok else FAIL, v.assessment, detail, name,
                                m.error / m.lsb, "LSB", m.margin_lsb, m.time))
    return out


def _no_sil_reason(ctx: _Context, feature: str, scenario: str) -> str | None:
    """Why a scenario has no SIL run: its run failed, or it has no component at all (a SIL
    requirement on it can never be met); None when its components are only on ECUs that this
    run does not select."""
    run = next((s for s in _feature_scenarios(ctx, feature) if s.name == scenario), None)
    if run is not None and run.error:
        return run.error
    if ctx.component_free.get((feature, scenario)):
        return f"scenario {scenario} has no component that an ECU runs: there is no SIL to check"
    return None


def _feature_scenarios(ctx: _Context, feature: str) -> list[ScenarioRun]:
    return next((f.scenarios for f in ctx.report.features if f.name == feature), [])


def _code_evidence(ctx: _Context, rid: str, v: Verification) -> list[Evidence]:
    from vmodel import assessments as A

    if v.component not in ctx.components:
        return []  # its ECU is not selected
    ecu, ecu_dir = ctx.components[v.component]
    try:
        if v.assessment == "no_float":
            found = _floats(ctx, v.component)
            c_file = _relative(ecu_dir / f"{v.component}.c")
            detail = f"no float or double type, constant or soft-float call in {c_file}" if not found else \
                f"floating point in {c_file}: {', '.join(found[:5])}"
            return [Evidence(rid, "code", PASS if not found else FAIL, v.assessment, detail, None,
                             float(len(found)), "uses", -float(len(found)))]
        mem = _memory(ctx, v.component)
        if mem is None:
            return [Evidence(rid, "code", ERROR, v.assessment, f"{v.component}: no compiler to measure its size")]
        measured = float(mem.rom if v.assessment == "rom" else mem.ram)
        o = A.assess_bound(measured, maximum=v.maximum, unit="B",
                           what=f"{v.assessment.upper()} of {v.component} ({mem.compiler})")
    except MbdError as e:
        return [Evidence(rid, "code", ERROR, v.assessment, str(e))]
    return [_evidence(v, rid, "code", o, None)]


def _floats(ctx: _Context, component: str) -> list[str]:
    """Floating point in the component: in its preprocessed source (types and constants), and in
    its object on the ECU's compiler (calls of the soft-float runtime)."""
    from codegen.inspect import find_float_calls, find_floating_point

    if component not in ctx.floats:
        ecu, ecu_dir = ctx.components[component]
        profile = ctx.ecus[ecu].profile
        c_file = ecu_dir / f"{component}.c"
        found = find_floating_point(c_file, ecu_dir, profile)
        calls = find_float_calls(c_file, ecu_dir, profile)
        if calls is None:
            ctx.report.notes.append(f"{component}: no compiler or nm for {profile.name}: only the source was "
                                    "checked for floating point")
        ctx.floats[component] = found + [f"{c_file.name}: calls {s}" for s in calls or ()]
    return ctx.floats[component]


def _memory(ctx: _Context, component: str):
    from codegen.inspect import measure_component_memory

    if component not in ctx.memory:
        ecu, ecu_dir = ctx.components[component]
        ctx.memory[component] = measure_component_memory(ecu_dir, component, ctx.ecus[ecu].profile)
    return ctx.memory[component]


def _children_evidence(rid: str, feature: FeatureReport) -> list[Evidence]:
    """A requirement verified by its decomposition: one piece of evidence that passes when every
    child (a requirement naming it as parent) has evidence and passes."""
    children = [c for c in feature.requirements if c.parent == rid]
    verdicts = {c.id: c.verdict for c in children}
    bad = [f"{i} {(v or 'untested').upper()}" for i, v in verdicts.items() if v != PASS]
    verdict = PASS if not bad else (ERROR if any(v == ERROR for v in verdicts.values()) else FAIL)
    detail = (f"every refining requirement passes: {', '.join(verdicts)}" if not bad
              else f"refining requirements that do not pass: {', '.join(bad)}")
    return [Evidence(rid, "children", verdict, "children", detail, None, float(len(children) - len(bad)),
                     "children", None)]


def _children_first(requirements: list) -> list:
    """The requirements ordered by their height in the parent tree (a leaf is 1, a parent one
    more than its highest child), stable: children before parents, since a requirement verified
    by its decomposition reads their verdicts. Computed without recursion: a chain of parents
    may be thousands long. (The parents form no cycle: the loader refuses one.)"""
    height = {r.id: 1 for r in requirements}
    parent = {r.id: r.parent if r.parent in height else None for r in requirements}
    waiting = {r.id: 0 for r in requirements}          # children whose height is not final yet
    for rid in parent:
        if parent[rid] is not None:
            waiting[parent[rid]] += 1
    ready = [rid for rid, n in waiting.items() if n == 0]  # the leaves
    while ready:     # from the leaves up: a height is final when every child's is
        rid = ready.pop()
        up = parent[rid]
        if up is not None:
            height[up] = max(height[up], height[rid] + 1)
            waiting[up] -= 1
            if waiting[up] == 0:
                ready.append(up)
    return sorted(requirements, key=lambda r: height[r.id])


def _assess(ctx: _Context, rs: RequirementSet, feature: FeatureReport) -> None:
    t0 = time.perf_counter()
    for r in _children_first(rs.requirements):
        rec = next(x for x in feature.requirements if x.id == r.id)
        for v in r.verified_by:
            if v.assessment == "children":
                rec.evidence += _children_evidence(r.id, feature)
            elif v.assessment in CODE_ASSESSMENTS:
                rec.evidence += _code_evidence(ctx, r.id, v)
            elif v.assessment in EQUIVALENCE_ASSESSMENTS:
                rec.evidence += _equivalence_evidence(ctx, rs, r.id, v)
            elif v.assessment == "margin":
                rec.evidence += _margin_evidence(ctx, rs, r.id, v)
            else:
                rec.evidence += _scenario_evidence(ctx, rs, r.id, v)
        verdict = rec.verdict
        ctx.say(f"{r.id}: {verdict.upper() if verdict else 'UNTESTED'} ({len(rec.evidence)} checks)")
    ctx.timed("assessments", time.perf_counter() - t0)


# ===================================================================== traceability, metrics
def _trace_code(ctx: _Context, rs: RequirementSet, feature: FeatureReport) -> None:
    from codegen.package import locate_blocks

    instances = {p.instance: p.component for (feature_name, _), placed in ctx.placed.items()
                 if feature_name == rs.feature for p in placed}
    located: dict[str, list] = {}
    positions: dict[str, object] = {}   # per component: the printer's positions, printed once
    for rec in feature.requirements:
        for t in rec.traces:
            inst = next((i for i in instances if t == i or t.startswith(i + "/")), None)
            if inst is None:
                continue  # a plant or a source: no generated code
            comp = instances[inst]
            if comp not in located:
                ecu, ecu_dir = ctx.components[comp]
                positions[comp] = _positions(ctx, comp)
                located[comp] = [(loc, ecu_dir) for loc in locate_blocks(ecu_dir, comp, positions[comp])]
            block = comp + t[len(inst):]
            found = []
            for loc, ecu_dir in located[comp]:
                # the component itself: its file header, which lists the requirements on it
                if (loc.kind == "component") if block == comp else \
                        (loc.kind != "component" and (loc.block == block or loc.block.startswith(block + "/"))):
                    found.append(CodeLocation(loc.block, _relative(ecu_dir / loc.file), loc.line, loc.function))
            if block == comp:
                # ... and every function of it: a requirement on the whole component is on all of its code
                ecu_dir = ctx.components[comp][1]
                found += [CodeLocation(comp, _relative(ecu_dir / f"{comp}.c"), fn.line, fn.name)
                          for fn in _entry_points(ecu_dir, comp, positions[comp])]
            rec.code += [w for w in found if w not in rec.code]


def _entry_points(ecu_dir: Path, comp: str, positions=None):
    """The component's own functions (``<comp>_init``, ``<comp>_step_<rate>``), not its helpers."""
    from codegen.package import locate_functions

    return [fn for fn in locate_functions(ecu_dir, comp, positions) if fn.name.startswith(comp + "_")]


def _positions(ctx: _Context, comp: str):
    """Where the printer put the component's code, recomputed by printing its ECU again
    (``codegen.package.recorded_positions``); None, so the committed file is read instead, when
    ``codegen --check`` did not find it current (the printer's positions would describe another text)."""
    from codegen.package import recorded_positions

    ecu, ecu_dir = ctx.components[comp]
    if ctx.report.codegen.get(ecu, ["not checked"]):
        return None
    return recorded_positions(ctx.ecus[ecu], ecu_dir, comp)


def _metrics(ctx: _Context) -> None:
    from codegen.inspect import component_lines

    for comp, (ecu, ecu_dir) in ctx.components.items():
        mem = _memory(ctx, comp)
        ctx.report.components.append(ComponentMetrics(
            ecu, comp, ctx.ecus[ecu].profile.name, _relative(ecu_dir / f"{comp}.c"), component_lines(ecu_dir, comp),
            mem.rom if mem else None, mem.ram if mem else None, mem.compiler if mem else "",
            functions=tuple(fn.name for fn in _entry_points(ecu_dir, comp))))


def _coverage(ctx: _Context, sets: list[RequirementSet]) -> None:
    """Run every scenario once more with the components built for coverage; gcovr reads it."""
    from mbd.scenario import build_scenario, load_model_module, scenarios_of
    from sil import harness
    from sil.build import build_component, coverage_report, reset_coverage

    t0 = time.perf_counter()
    builds = {}
    for comp, (ecu, ecu_dir) in ctx.components.items():
        try:
            builds[comp] = build_component(ecu_dir, comp, "coverage")
            reset_coverage(builds[comp])
        except MbdError as e:
            ctx.say(f"coverage build of {comp} failed: {e}")
            ctx.report.notes.append(f"coverage build of {comp} failed: {e}")
    ran = set()
    for rs in sets:
        module = load_model_module(rs.model)
        for sc in scenarios_of(module).values():
            placed = {p.component for p in ctx.placed.get((rs.feature, sc.name), [])} & set(builds)
            if placed:
                try:
                    harness.run(build_scenario(module, sc), sc.t_end, "sil", dt=sc.dt, variant="coverage",
                                generated=Path(ctx.opts.generated_dir))
                    ran |= placed
                except MbdError as e:
                    ctx.say(f"coverage run of {sc.name} failed: {e}")
                    ctx.report.notes.append(f"coverage run of {sc.name} failed: {e}")
    import tempfile

    # a scratch folder, copied into the report (coverage/<component>/) by vmodel.report.write_report
    out = Path(tempfile.mkdtemp(prefix="mbd-coverage-"))
    for m in ctx.report.components:
        if m.component in builds and m.component in ran:
            try:
                cov = coverage_report(builds[m.component], out / m.component)
            except MbdError as e:
                ctx.say(f"coverage report of {m.component} failed: {e}")
                ctx.report.notes.append(f"coverage report of {m.component} failed: {e}")
                continue
            m.statements_pct, m.branches_pct = cov.statements_pct, cov.branches_pct
            m.coverage_dir = str(out / m.component)
            ctx.say(f"coverage of {m.component}: statements {cov.statements_pct:.1f} %, "
                    f"branches {cov.branches_pct:.1f} %")
    ctx.timed("coverage", time.perf_counter() - t0)


# ===================================================================== the job
def verify(opts: Options | None = None) -> VerifyReport:
    """Run the V (see the module docstring) and return what it found. Raises ``MbdError`` on bad
    input (unknown feature or ECU, malformed requirement file); failing requirements are not
    errors: they are in the report."""
    opts = opts or Options()
    report = VerifyReport(started=_dt.datetime.now().astimezone().isoformat(timespec="seconds"),
                          tool_version=_tool_version())
    t_start = time.perf_counter()
    t0 = time.perf_counter()
    sets = _select_features(opts)
    ctx = _Context(opts, report, _select_ecus(opts))
    # the traces of every feature in the folder, not only the selected ones: the generated C is one
    # artefact, and its comments must not depend on what this run verifies
    traces = load_traces(opts.requirements_dir)     # also: IDs unique across every file
    ctx.timed("load", time.perf_counter() - t0)
    ctx.say(f"{sum(len(rs.requirements) for rs in sets)} requirements of {len(sets)} feature(s) loaded and "
            f"checked against their models")
    _codegen_check(ctx, traces)
    for rs in sets:
        feature = FeatureReport(rs.feature, rs.model, rs.file, rs.title)
        feature.requirements = [RequirementRecord(r.id, r.text, r.level, r.parent, r.rationale, r.traces,
                                                  "; ".join(v.summary() for v in r.verified_by), r.source)
                                for r in rs.requirements]
        report.features.append(feature)
        _run_scenarios(ctx, rs, feature)
        _trace_code(ctx, rs, feature)
        _assess(ctx, rs, feature)
    _metrics(ctx)
    if opts.coverage:
        _coverage(ctx, sets)
    report.timings["total"] = time.perf_counter() - t_start
    return report


def _tool_version() -> str:
    from importlib import metadata

    try:
        return f"mbd {metadata.version('mbd')}"
    except metadata.PackageNotFoundError:
        return "mbd (not installed)"


def progress_to_stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
