"""Back-to-back comparison of two runs of the same scenario (ISO 26262-6 back-to-back testing).

* **Bit-exact** (MIL-fixed against SIL): every logged signal's stored values equal at every
  sample; the first divergence (time, signal, both values) is reported.
* **Tolerance** (MIL-float against SIL): per signal, ``|got - ref| <= max(abs, rel * |ref|)`` at
  every sample, as Simulink Test defines a tolerance; the maximum error is reported in physical
  units and in LSBs of the signal's fixed-point type.

Default tolerances are derived from the types (:func:`type_tolerance`): a fixed-point signal is
allowed ``TOLERANCE_LSB`` LSBs of its type (the quantization of the controller's inputs,
parameters and output reaches every signal of the loop as a bounded disturbance of a few LSBs;
the closed loop's gain around it is what the margin of 64 is for), with ``rel`` 1 %; a double
signal (a plant output) gets the LSB of the component inport it drives, the finest quantization
the loop can see it through.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mbd.simulate import SimResult
from mbd.types import DataType

TOLERANCE_LSB = 64
TOLERANCE_REL = 0.01


@dataclass(frozen=True)
class Divergence:
    time: float
    signal: str
    reference: float
    value: float

    def __str__(self) -> str:
        return f"{self.signal} at t={self.time:g} s: reference {self.reference!r}, got {self.value!r}"


@dataclass(frozen=True)
class SignalComparison:
    name: str
    ok: bool
    max_error: float                 # physical units
    max_error_lsb: float | None      # in LSBs of the signal's fixed-point type
    worst_time: float
    tolerance: tuple[float, float]   # (abs, rel); (0, 0) for bit-exact
    first_divergence: Divergence | None


@dataclass
class Comparison:
    kind: str                        # "bit-exact" or "tolerance"
    reference: str
    candidate: str
    signals: list[SignalComparison] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(s.ok for s in self.signals)

    @property
    def first_divergence(self) -> Divergence | None:
        found = [s.first_divergence for s in self.signals if s.first_divergence is not None]
        return min(found, key=lambda d: d.time) if found else None

    def table(self) -> str:
        head = f"{self.reference} vs {self.candidate} ({self.kind})"
        rows = [head, f"  {'signal':<14}{'verdict':<9}{'max error':>14}{'[LSB]':>10}  {'tolerance'}"]
        for s in self.signals:
            lsb = f"{s.max_error_lsb:.1f}" if s.max_error_lsb is not None else "-"
            tol = "exact" if self.kind == "bit-exact" else f"max({s.tolerance[0]:.3g}, {s.tolerance[1]:g}*|ref|)"
            rows.append(f"  {s.name:<14}{'pass' if s.ok else 'FAIL':<9}{s.max_error:>14.6g}{lsb:>10}  {tol}")
        if self.first_divergence is not None:
            rows.append(f"  first divergence: {self.first_divergence}")
        return "\n".join(rows)


def _lsb(t: DataType | None) -> float | None:
    return 2.0 ** -t.frac if t is not None and t.is_fixed else None


def compare_bitexact(ref: SimResult, got: SimResult, signals: list[str] | None = None,
                     names: tuple[str, str] = ("MIL-fixed", "SIL")) -> Comparison:
    """Stored values equal at every sample, for every (or the given) logged signal."""
    cmp = Comparison("bit-exact", *names)
    for name in signals or ref.names:
        a, b = ref.stored[name], got.stored[name]
        n = min(len(a), len(b))
        bad = np.flatnonzero(a[:n] != b[:n])
        err = np.abs(ref.signals[name][:n] - got.signals[name][:n])
        worst = int(np.argmax(err)) if n else 0
        first = None
        if bad.size or len(a) != len(b):
            k = int(bad[0]) if bad.size else n
            first = Divergence(float(ref.time[min(k, len(ref.time) - 1)]), name,
                               float(ref.signals[name][k]) if k < len(a) else float("nan"),
                               float(got.signals[name][k]) if k < len(b) else float("nan"))
        lsb = _lsb(ref.types.get(name))
        cmp.signals.append(SignalComparison(name, first is None, float(err[worst]) if n else 0.0,
                                            float(err[worst]) / lsb if lsb and n else None,
                                            float(ref.time[worst]) if n else 0.0, (0.0, 0.0), first))
    return cmp


def type_tolerance(t: DataType | None, lsb_of_reader: float | None = None) -> tuple[float, float]:
    """(abs, rel) for a signal of type ``t`` (see the module docstring)."""
    lsb = _lsb(t) or lsb_of_reader
    return (TOLERANCE_LSB * lsb if lsb else 0.0, TOLERANCE_REL)


def compare_tolerance(ref: SimResult, got: SimResult, tolerances: dict[str, tuple[float, float]],
                      signals: list[str] | None = None,
                      names: tuple[str, str] = ("MIL-float", "SIL")) -> Comparison:
    """``|got - ref| <= max(abs, rel * |ref|)`` at every sample, per signal."""
    cmp = Comparison("tolerance", *names)
    for name in signals or ref.names:
        a, b = ref.signals[name], got.signals[name]
        tol_abs, tol_rel = tolerances[name]
        err = np.abs(b - a)
        bound = np.maximum(tol_abs, tol_rel * np.abs(a))
        bad = np.flatnonzero(err > bound)
        worst = int(np.argmax(err))
        first = Divergence(float(ref.time[bad[0]]), name, float(a[bad[0]]), float(b[bad[0]])) if bad.size else None
        lsb = _lsb(got.types.get(name))
        cmp.signals.append(SignalComparison(name, not bad.size, float(err[worst]),
                                            float(err[worst]) / lsb if lsb else None, float(ref.time[worst]),
                                            (tol_abs, tol_rel), first))
    return cmp


def reader_tolerances(program, result: SimResult) -> dict[str, tuple[float, float]]:
    """The tolerance of each logged signal of ``result`` (:func:`type_tolerance`): a double signal
    that drives a component inport gets that inport's LSB. ``program`` is the MIL-fixed program
    of the same model (``mbd.compiler.Program``), where the inports' conversions are visible."""
    from mbd.diagram import Inport

    reader_lsb: dict[int, float] = {}
    for code in program.blocks:
        if isinstance(code.block, Inport) and code.component is not None:
            for op in code.output_ops:
                if op.kind == "convert" and op.dst.type.is_fixed:
                    reader_lsb[op.args[0].id] = 2.0 ** -op.dst.type.frac
    by_name = {sig.name: sig.var for sig in program.signals}
    return {n: type_tolerance(result.types[n] if result.types[n].is_fixed else None,
                              reader_lsb.get(by_name[n].id)) for n in result.names}


@dataclass(frozen=True)
class ToleranceMargin:
    """How far a tolerance comparison is from failing: the smallest ``bound - |got - ref|`` over
    every signal and sample, in LSBs of that signal (its type's, or its reader's)."""

    margin_lsb: float
    signal: str
    time: float
    error: float          # |got - ref| there, physical units
    bound: float          # the allowed error there, physical units
    lsb: float            # the LSB the margin is counted in (1.0: the signal's own units)


def tolerance_margin(ref: SimResult, got: SimResult, tolerances: dict[str, tuple[float, float]],
                     signals: list[str] | None = None) -> ToleranceMargin:
    """The worst point of :func:`compare_tolerance` (negative margin: violated by that much).

    The margin is taken over the signals with an LSB (their own type's or their reader's): a
    signal without one (a scenario source such as a set speed, identical in both runs) has only
    the relative tolerance, which is 0 wherever the signal is 0, and would report a margin of 0
    that says nothing about the implementation; it is still checked by :func:`compare_tolerance`.
    With no signal with an LSB, every signal counts, in its own units."""
    worst: ToleranceMargin | None = None
    names = list(signals or ref.names)
    with_lsb = [n for n in names if tolerances[n][0] > 0]
    for name in with_lsb or names:
        a, b = ref.signals[name], got.signals[name]
        n = min(len(a), len(b))
        tol_abs, tol_rel = tolerances[name]
        lsb = tol_abs / TOLERANCE_LSB if tol_abs > 0 else 1.0
        bound = np.maximum(tol_abs, tol_rel * np.abs(a[:n]))
        err = np.abs(b[:n] - a[:n])
        room = (bound - err) / lsb
        k = int(np.argmin(room))
        cand = ToleranceMargin(float(room[k]), name, float(ref.time[k]), float(err[k]), float(bound[k]), lsb)
        if worst is None or cand.margin_lsb < worst.margin_lsb:
            worst = cand
    if worst is None:
        raise ValueError("no signals to compare")
    return worst
