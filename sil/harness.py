"""The closed-loop harness: one scenario, the controller as MIL-float, MIL-fixed or SIL.

The same model, plant, tick procedure and logging serve every implementation, and every run
returns the same :class:`mbd.simulate.SimResult`:

* ``mil-float`` / ``mil-fixed``: the Python backend, components in double or in their types;
* ``sil``: each component is its generated C (``<generated>/<ecu>/``, found through the ECU map), built with ``sil.build``;
  the Python backend runs the plant and calls the C step once per controller tick
  (``mbd.pybackend.ExternalComponent``): no Python round trip per block;
* ``sil-accelerated``: the whole loop in C: the plant printed by the double-precision backend
  (``codegen.closedloop``) and the component through the same generated step functions.

Before running, the built code's interface and the manifest's model hash are checked against the
model (``sil.build.check_interface``): a stale ``generated_c/`` is refused.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from codegen.closedloop import integer_signals, print_closed_loop
from codegen.cprint import print_component
from codegen.ecu import ECU
from codegen.manifest import ComponentManifest
from mbd import fixpt
from mbd.block import seconds_to_fraction
from mbd.compiler import component_interface
from mbd.diagram import Diagram
from mbd.errors import SilError
from mbd.pybackend import ExternalComponent
from mbd.schedule import ExternalCall, tick_plan
from mbd.simulate import SimResult, Simulator, time_column
from sil.build import build_component, build_unit, check_interface

IMPLEMENTATIONS = ("mil-float", "mil-fixed", "sil", "sil-accelerated")
#: where the generated C is when no folder is given: ``generated_c`` of the working directory
#: (the command line passes the configured folder, ``[tool.mbd] generated``)
DEFAULT_GENERATED = Path("generated_c")


@dataclass(frozen=True)
class Placement:
    """Where a component of the model is generated: its ECU folder and C name."""

    ecu_dir: Path
    name: str


def find_placements(model: Diagram, ecus: Mapping[str, ECU], generated: Path | None = None) -> dict[str, Placement]:
    """For every component of ``model``, where the ECU of the ECU map ``ecus`` (ECU name ->
    ``codegen.ecu.ECU``) that runs it has its generated C: ``<generated>/<ecu>/`` (``generated``
    defaults to :data:`DEFAULT_GENERATED`). A component that no ECU runs is a SilError."""
    # absolute: the accelerated loop's C includes the component sources by this path, from elsewhere
    generated = (Path(generated) if generated is not None else DEFAULT_GENERATED).resolve()
    by_name = {}
    for ecu in ecus.values():
        for entry in ecu.components:
            name = entry.build().name
            by_name[name] = Placement(generated / ecu.name, name)
    found = {}
    for comp in model.components().values():
        if comp.name not in by_name:
            raise SilError(f"{comp.path}: no ECU of the ECU map runs a component named {comp.name!r}")
        found[comp.path] = by_name[comp.name]
    return found


def _external(built: Any, program, path: str) -> ExternalComponent:
    """Adapt a built component to the Python backend: inports in, outports of the rate out.

    Which step functions are called, in which order (the ECU scheduler's: fastest first, then by
    offset) and which outports each returns is the tick plan's call of the component
    (``mbd.schedule.ExternalCall``). Ports are matched to struct members by name (the manifest's
    ``name`` -> ``c_name``), never by position: the closed loop lists a component's ports in its
    own order (``ComponentIO``), which need not be the order of the generated structs (the
    component program's)."""
    planned = next(c for c in tick_plan(program, [path]).outputs
                   if isinstance(c, ExternalCall) and c.component == path)
    io = program.component_io[path]
    rate_index = {(seconds_to_fraction(r.period), seconds_to_fraction(r.offset)): i
                  for i, r in enumerate(program.rates)}
    in_member = _members_by_port(built, "inputs", [n for n, _ in io.inports])
    out_member = _members_by_port(built, "outputs", [n for n, _ in io.outports])
    inp, out, state, cal = built.new_inputs(), built.new_outputs(), built.new_state(), built.default_cal()
    step_of_rate = {}
    for suffix in built.rates:
        period, offset = _rate_of_suffix(built, suffix)
        key = (seconds_to_fraction(period), seconds_to_fraction(offset))
        if key not in rate_index:
            raise SilError(f"{built.component}: the rate {period:g} s (offset {offset:g} s) of "
                           f"{built.component}_step_{suffix} is not a rate of the model")
        step_of_rate[rate_index[key]] = built.step(suffix)
    setters = [(in_member[n], j) for j, (n, _) in enumerate(planned.inports)]
    calls, outputs = [], {}
    for ri, written in zip(planned.rates, planned.outports):
        if ri not in step_of_rate:
            raise SilError(f"{built.component}: the model runs it at {program.rates[ri]}, but its "
                           "generated code has no step function for that rate")
        outs = [(out_member[n], n) for n, _ in written]

        def call(*values, step=step_of_rate[ri], outs=outs):
            for member, j in setters:
                setattr(inp, member, values[j])
            step(state, cal, inp, out)
            return tuple(getattr(out, m) for m, _ in outs)
        calls.append((ri, call))
        outputs[ri] = [n for _, n in outs]
    init = getattr(built.lib, f"{built.component}_init")
    ext = ExternalComponent(calls, outputs)
    ext.state = state  # type: ignore[attr-defined]
    ext.reset = lambda: (init(state), ffi_zero(built, inp), ffi_zero(built, out))  # type: ignore[attr-defined]
    return ext


def _members_by_port(built: Any, kind: str, ports: list[str]) -> dict[str, str]:
    """Port name -> struct member, from the manifest's ``inputs`` or ``outputs``; every port of the
    model's component must be one (the interface check has compared the lists already)."""
    member = {e.name: e.c_name for e in _manifest_of(built).fields(kind)}
    missing = [p for p in ports if p not in member]
    if missing:
        raise SilError(f"ECU {built.ecu}, component {built.component}: the manifest's {kind} have no "
                       f"{', '.join(missing)}")
    return member


def ffi_zero(built: Any, struct: Any) -> None:
    """Zero a cffi struct in place (the interface structs between runs)."""
    built.ffi.memmove(struct, bytes(built.ffi.sizeof(struct[0])), built.ffi.sizeof(struct[0]))


def _manifest_of(built: Any) -> ComponentManifest:
    if built.manifest is None:
        raise SilError(f"ECU {built.ecu}, component {built.component}: no manifest entry")
    return built.manifest


def _rate_of_suffix(built: Any, suffix: str) -> tuple[float, float]:
    for r in _manifest_of(built).rates:
        if r.function == f"{built.component}_step_{suffix}":
            return float(r.period), float(r.offset if r.offset is not None else 0.0)
    raise SilError(f"{built.component}: the manifest has no rate {suffix!r}")


class Runner:
    """A model prepared once for an implementation; :meth:`run` can be timed on its own."""

    def __init__(self, model: Diagram, implementation: str, dt: float | None, variant: str,
                 generated: Path | None, cache_dir: Path | None,
                 placements: dict[str, Placement] | None = None, ecus: Mapping[str, ECU] | None = None):
        if implementation not in IMPLEMENTATIONS:
            raise SilError(f"unknown implementation {implementation!r}; expected one of {', '.join(IMPLEMENTATIONS)}")
        self.model, self.implementation = model, implementation
        #: every build this run loads (the components, then the accelerated loop's unit); each
        #: says whether it came from the cache (``from_cache``) or was compiled now
        self.builds: list[Any] = []
        if implementation in ("mil-float", "mil-fixed"):
            self.sim = Simulator(model, mode=implementation[4:], dt=dt, diagnostics="record")
            return
        if placements is None:
            if ecus is None:
                raise SilError(f"{model.name}: a {implementation} run needs the ECU map (ecus=) or the "
                               "placements of its components (placements=)")
            placements = find_placements(model, ecus, generated)
        self.probe = Simulator(model, mode="fixed", dt=dt, diagnostics="off")
        built = {}
        for path, where in placements.items():
            b = build_component(where.ecu_dir, where.name, variant, cache_dir)
            check_interface(b, model.find(path[len(model.name) + 1:]))
            built[path] = b
        self.builds = list(built.values())
        if implementation == "sil":
            self.externals = {path: _external(b, self.probe.program, path) for path, b in built.items()}
            self.sim = Simulator(model, mode="fixed", dt=dt, externals=self.externals, diagnostics="record")
        else:
            if not placements:
                # the accelerated loop takes its target header from a component's ECU folder
                raise SilError(f"{model.name}: a sil-accelerated run needs a component whose generated C it "
                               "runs, and the model has none (run it as mil-fixed)")
            self.unit = _accelerated_unit(model, self.probe, placements, variant, cache_dir)
            self.builds.append(self.unit)
            self._run_split = self.unit.function(f"{self.unit.name}_run_split")
            # where each signal's arrays are, worked out once: (name, its row of the log, its row
            # of the stored log or None for a double), and (key, is double, type) of the states
            p = self.probe.program
            rows = {i: j for j, i in enumerate(integer_signals(p))}
            self._signal_plan = [(sig.name, i, rows.get(i)) for i, sig in enumerate(p.signals)]
            self._signal_names = [sig.name for sig in p.signals]
            self._n_integer = len(rows)
            self._state_plan = [(f"{st.origin}/{st.name}", st.type.is_float, st.type) for st in p.states]
            self._units = {sig.name: sig.unit for sig in p.signals}
            self._types = {sig.name: sig.var.type for sig in p.signals}
            self._n_ticks: dict[float, int] = {}
            self._time: dict[int, np.ndarray] = {}

    def run(self, t_end: float) -> SimResult:
        if self.implementation != "sil-accelerated":
            for ext in getattr(self, "externals", {}).values():
                ext.reset()  # every run starts from the component's initial state
            res = self.sim.run(t_end)
            res.mode = self.implementation
            return res
        return self._run_accelerated(t_end)

    def _run_accelerated(self, t_end: float) -> SimResult:
        """The whole loop in C (``<loop>_run_split``), logging straight into the result's arrays.

        The C loop writes every double signal and the real value of every other signal into one
        ``float64`` buffer, and the stored integers of the others into one ``int64`` buffer
        (:func:`codegen.closedloop.print_closed_loop`); each signal's arrays are rows of these
        (views), so nothing is converted after the run. The result is the one
        :func:`mbd.simulate.result_from_logs` builds from ``<loop>_run``'s log, to the bit
        (``tests/sil/test_harness.py`` compares). The time column is computed once per number of
        ticks and shared, **read-only** (``time.flags.writeable`` is False), by the results of
        this runner with that many ticks."""
        n = self._n_ticks.get(t_end)
        if n is None:
            n = self._n_ticks[t_end] = self.probe.n_ticks(t_end)
        ffi = self.unit.ffi
        # uninitialised: the loop writes every sample of every signal (each tick logs before it
        # can end), and zeroing 8 bytes per sample first would cost a tenth of the run
        logs = np.empty((len(self._signal_plan), n + 1), dtype=np.float64)
        ints = np.empty((self._n_integer, n + 1), dtype=np.int64)
        final = np.empty(max(1, len(self._state_plan)), dtype=np.float64)
        self._run_split(n, ffi.from_buffer("double[]", logs),
                        ffi.from_buffer("int64_t[]", ints) if self._n_integer else ffi.NULL,
                        ffi.from_buffer("double[]", final))
        time = self._time.get(n)
        if time is None:
            time = time_column(self.probe.program.base_tick, n)
            time.flags.writeable = False
            self._time = {n: time}      # one column kept: the last length asked for
        signals = dict(zip(self._signal_names, logs))
        stored = {name: (logs[i] if j is None else ints[j]) for name, i, j in self._signal_plan}
        finals = {key: (v if is_float else fixpt.real(int(v), t))
                  for (key, is_float, t), v in zip(self._state_plan, final.tolist())}
        return SimResult(time, signals, stored, dict(self._units), dict(self._types), "sil-accelerated",
                         finals, self.model.name)


def prepare(model: Diagram, implementation: str = "sil", dt: float | None = None, variant: str = "default",
            generated: Path | None = None, cache_dir: Path | None = None,
            placements: dict[str, Placement] | None = None, ecus: Mapping[str, ECU] | None = None) -> Runner:
    """Compile and build once (interface checked); then ``.run(t_end)``. ``placements`` (component
    path -> :class:`Placement`) says where each component's generated code is; without it
    :func:`find_placements` looks each component up in the ECU map ``ecus`` (ECU name ->
    ``codegen.ecu.ECU``), under ``generated`` (default :data:`DEFAULT_GENERATED`). A SIL run needs
    one of the two. ``cache_dir``: the build cache (default ``sil.build.default_cache_dir()``)."""
    return Runner(model, implementation, dt, variant, generated, cache_dir, placements, ecus)


def run(model: Diagram, t_end: float, implementation: str = "sil", dt: float | None = None,
        variant: str = "default", generated: Path | None = None, cache_dir: Path | None = None,
        placements: dict[str, Placement] | None = None, ecus: Mapping[str, ECU] | None = None) -> SimResult:
    """Run ``model`` to ``t_end`` with its components implemented as ``implementation``
    (arguments as :func:`prepare`)."""
    return prepare(model, implementation, dt, variant, generated, cache_dir, placements, ecus).run(t_end)


def _accelerated_unit(model: Diagram, probe: Simulator, placements: dict[str, Placement], variant: str,
                      cache_dir: Path | None):
    p = probe.program
    codes = {path: print_component(component_interface(model.find(path[len(model.name) + 1:])).program,
                                   comp_path=path, name=where.name) for path, where in placements.items()}
    # the loop's C name must differ from every component's (print_closed_loop refuses a clash)
    taken = {w.name for w in placements.values()}
    loop_name = next(n for n in ("loop", *(f"loop{i}" for i in range(1, len(taken) + 2))) if n not in taken)
    src = print_closed_loop(p, loop_name, components=codes)
    includes = "".join(f'#include "{(w.ecu_dir / (w.name + ".c")).as_posix()}"\n' for w in placements.values())
    # the loop's own target header, first in the unit: the ECU's, with double-to-fixed
    # conversions enabled (the plant side quantizes the sensor values); its include guard makes
    # the ECU files' own #include "mbd_target.h" (included after it) a no-op. It is part of the
    # source text, not a file in a temporary folder, so that the unit's text (and with it the
    # build cache's key) is the same for the same generated C: a second run reuses the build.
    ecu_target = next(iter(placements.values())).ecu_dir / "mbd_target.h"
    target = ecu_target.read_text().replace("#define MBD_USE_FLOAT 0", "#define MBD_USE_FLOAT 1")
    cdef = (f"int64_t {loop_name}_run(int64_t n_ticks, double *log, double *final_states);\n"
            f"int64_t {loop_name}_run_split(int64_t n_ticks, double *log, int64_t *stored, double *final_states);")
    return build_unit(loop_name, target + "\n" + src + includes,
                      include_dirs=sorted({w.ecu_dir for w in placements.values()}),
                      variant=variant, cache_dir=cache_dir, cdef=cdef)
