"""Randomized differential testing of the whole toolchain (issue 4 section 5, issue 9 section 7).

The Csmith / SLforge idea applied to our own generator: random *valid* controller diagrams go
through the whole pipeline -- block lowering, the step IR, the Python backend (MIL-fixed), the C
printer, the packaging (one ECU folder per batch, manifest included), ``sil.build`` with its
interface checks, the runtime header, gcc or clang with UBSan -- and the compiled C must agree bit
for bit with MIL-fixed on every output and every state, at every step, with no sanitizer report.

What is drawn (:data:`FEATURES`, all on by default):

* types: sfix/ufix of 4..32 bits with fraction lengths from negative to beyond the word, standard
  integers, boolean, and (``float``) double and single, so that blocks mix fixed and float operands
  and outputs both ways (a float output of fixed operands, a fixed output of float ones);
* inputs: uniform stored values with 5% extremes, 10% rounding ties and 5% small values; floating
  inports get moderate values, binary ties and (``float_extremes``) in 15% of the steps +-DBL_MAX,
  1e308, values beyond 2**63, subnormals (5e-324), +-0, +-inf and NaN (:data:`DOUBLE_EXTREMES`);
* rates (``multirate``, ``offsets``): up to three slower rates, with offsets, multiples of each
  other; RateTransitions fast to slow and slow to fast, ``delay=True`` where RateTransition allows
  it (slow to fast between rates of the same offset); periods written as users write them
  (``3 * 0.1`` next to ``0.3``);
* calibrations (``calibrations``): the spec field ``cal`` (``{calibration name: stored value}``,
  type extremes 2 times in 5) is written into a copy of the C calibration struct before stepping.
  MIL-fixed binds calibrations as constants (``mbd.pybackend`` prints ``param.stored``), so the
  MIL program gets the same stored values (:func:`apply_calibrations`): the C path is the struct,
  the MIL path the program -- the C must read its struct, not an inlined default;
* every block kind of :data:`GENERATORS`, Lookup1D and (``lookup2d``) Lookup2D included, fixed and
  float breakpoints and tables;
* closed loops (``closed_loops``, :func:`check_loops`): a PiecewiseLinear and/or a double Lookup1D
  on the plant side of an integrator, a component with a Lookup1D inside, accelerated SIL (one C
  unit, ``sil.harness``/``codegen.closedloop``) against MIL-fixed.

* :func:`random_spec` draws a diagram as a **spec**: plain JSON data (inports, blocks with their
  parameters and wiring, outports, calibrations), so that a failing diagram can be saved, replayed
  and shrunk (:data:`SPEC_VERSION` 2; :func:`migrate` loads version 1). :func:`build_component`
  turns a spec into a :class:`~mbd.diagram.Component`; :func:`random_valid_spec` draws specs until
  one is valid (a :class:`~mbd.errors.CodegenError` for an intermediate wider than 64 bits or a
  :class:`~mbd.errors.ParameterError` for an unrepresentable parameter rejects a draw; the
  rejections are counted; a block the C printer does not print is *kept*, and fails its build).
* :func:`check_specs` / :func:`check_component` package the components of a batch as one ECU folder
  (``codegen.package``), build them with ``sil.build.build_components`` (the interface check of
  every component: manifest against model, built structs against manifest; a refusal is a
  ``build_error`` of its component) with ``-fsanitize=undefined -fno-sanitize-recover=undefined``
  on top of sil.build's flags, and step C and MIL-fixed side by side. ``strict`` batches are also
  compiled with :data:`STRICT_FLAGS` (tests/codegen's, with -Werror): a warning is a
  ``build_error`` of its component. Outputs and states compare by value, floats by bit pattern
  (``-0.0`` is not ``0.0``) except that two NaNs are equal whatever their payload and sign
  (:func:`_same`: C and Python make NaNs their own ways). A UBSan report ends the process that
  runs the code, so the stepping runs in a forked worker whose stderr goes to a file: the parent
  sees which component it was running, reads the report, and resumes the batch after it.
* :func:`shrink` reduces a failing spec (removing blocks, outports, inports and calibrations,
  rewiring, fewer table points, no offsets, simpler types and modes) to a small one that still
  fails; :func:`save_regression` (and :func:`save_loop_regression` for loops) keeps it under
  ``tests/sil/regressions/``, which ``tests/sil/test_differential.py`` replays every run.
* :func:`run_campaign` runs ``n`` diagrams (and ``loops`` closed loops) from one seed on ``jobs``
  worker processes and returns a :class:`Summary`: counts per block kind, type family
  (:func:`block_family`) and feature (:func:`spec_features`), mismatches, sanitizer reports, build
  errors, rejected draws, and the known defect of issue 9 each failure most likely shows
  (:func:`known_defect`). ``benchmarks/differential.py`` is its command line.

Feedback is drawn only through ``UnitDelay``, ``Delay`` and forward-Euler ``DiscreteIntegrator``
blocks (none of which feeds its input through), so a drawn diagram never has an algebraic loop.
Every other block input is wired to an *earlier* signal of the same rate. Block names are
``b<n>``, and now and then a name the C printer must sanitize or keep apart from its own
identifiers. :data:`AVOID` (empty by default: everything is drawn) is the temporary switch that
steers the generator around the patterns of known open defects (:data:`KNOWN_DEFECTS`), each kept
in view by a strict-xfail regression.
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import math
import multiprocessing
import multiprocessing.connection
import os
import random
import re
import shutil
import struct
import tempfile
import time
import traceback
import uuid
from collections import Counter
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from mbd import blocks as B
from mbd.errors import CodegenError, MbdError, ParameterError
from mbd.fixpt import Overflow, Rounding
from mbd.types import BOOLEAN, DOUBLE, SINGLE, DataType, fixdt, parse_type

#: 2: the ``cal`` field (calibration stored values written before stepping); a version-1 spec
#: loads as one with ``cal = {}`` (:func:`migrate`)
SPEC_VERSION = 2
# plain strings (the specs are printed as reproducers), taken from the one definition in mbd.fixpt
ROUNDINGS = tuple(m.value for m in Rounding)
OVERFLOWS = tuple(m.value for m in Overflow)
#: component periods (whole milliseconds, so every rate is a whole number of ECU base ticks)
PERIODS = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1)
#: the flags of every fuzz build (on top of the C99 and host-build flags)
UBSAN_FLAGS = ("-fsanitize=undefined", "-fno-sanitize-recover=undefined")
REGRESSIONS = Path(__file__).resolve().parents[1] / "sil" / "regressions"

#: Patterns of known, open toolchain bugs that the generator can steer around, so that a campaign
#: can find other ones; each has a strict-xfail replay in tests/sil/regressions/ that keeps it in
#: view (when the bug is fixed the replay passes, the xfail fails, and the entry here goes). The
#: default is the empty set: **everything is drawn**. ``benchmarks/differential.py --avoid-known``
#: (or ``AVOID |= KNOWN_DEFECTS``) steers around all of them:
#:
#: * ``mixed_float_fixed`` (issue 9 defects 1 and 2: the C of mixed fixed/float ops, e.g. a Divide
#:   with a float output and a fixed divisor, misses parentheses; double->fixed scales in double
#:   before rounding): every draw is either all fixed-point or all floating (booleans allowed).
#: * ``nan_inputs`` (defects 3 and 11: NaN->boolean gives 1 in C; NaN compared unequal): no NaN on
#:   floating inports, and no boolean type nor boolean-valued block (:data:`_BOOLEAN_KINDS`) in an
#:   all-float draw (inf arithmetic -- 0 * inf, inf / inf, x / 0 -- makes NaNs inside, which reach
#:   a conversion to boolean otherwise).
#: * ``multirate_held`` (defect 4: multi-rate components with held values are refused by
#:   sil.build's interface check, "states: the manifest has 1 more"): single-rate draws only.
#: * ``lookup2d`` (defect 6: Lookup2D is not printed as C): no Lookup2D.
#: * ``dead_blocks`` (defect 8: dead blocks leave unused const locals, -Wunused-variable under
#:   -Werror): every signal no block reads gets an outport; and since folding leaves dead locals
#:   too (a CompareToConstant that is always true, a transfer function term nothing reads), the
#:   strict compile adds ``-Wno-unused-variable -Wno-unused-but-set-variable`` while it is avoided.
#: * ``same_signal_twice`` (defect 9: one signal on both inputs of MinMax/RelationalOperator,
#:   clang -Wtautological-compare; LogicalOperator XOR too): those blocks and Switch read
#:   distinct signals.
#: * ``float_periods`` (defect 10: sample periods compared as floats, 0.3 vs 3*0.1): slow periods
#:   are rounded to whole microseconds.
#: * ``loop_two_lookups`` (defect 5: accelerated SIL with a lookup outside and one inside the
#:   component has a duplicate ``mbd_lut_1``): the closed loops have no lookup inside.
#: * ``time_inside`` (defect 7: the ``time`` op is refused in C): no time source inside the
#:   closed loops' components.
#: * ``step_on_tick`` (defect 12: a Step exactly on a tick acts h/6 early in RK4): the closed
#:   loops' plant-side Step switches between ticks.
#:
#: Patterns of bugs fixed since (their checks stay, should they be listed again):
#: ``commit_reads_state`` (fixed in 32ff4ca), ``state_copied_twice`` and ``snapshot_name_clash``
#: (fixed in 6fa13e2); see the regressions mismatch_*.json and build_error_*.json.
AVOID: set[str] = set()
KNOWN_DEFECTS = frozenset({"mixed_float_fixed", "nan_inputs", "multirate_held", "lookup2d", "dead_blocks",
                           "same_signal_twice", "float_periods", "loop_two_lookups", "step_on_tick", "time_inside"})

#: What the generator draws (issue 9, section 7); a name taken out of this set is not drawn. The
#: default is all of them.
#:
#: * ``float``: double and single signals, parameters and states, mixed fixed/float ops;
#: * ``float_extremes``: +-DBL_MAX, 1e308, values beyond 2**63, subnormals, +-0, +-inf, NaN on
#:   floating inports (a share of the steps);
#: * ``multirate`` / ``offsets``: slower rates, with offsets, rate transitions in both directions
#:   (``delay=True`` between rates of the same offset, as RateTransition requires);
#: * ``calibrations``: non-default calibration values (type extremes included) written into the C
#:   calibration struct before stepping; MIL-fixed binds calibrations as constants, so its program
#:   gets the same stored values (spec field ``cal``);
#: * ``lookup2d``: Lookup2D blocks (Lookup1D is always drawn);
#: * ``closed_loops``: small accelerated-SIL loops with a plant-side lookup (:func:`check_loops`);
#: * ``strict``: every other batch is also compiled with the strict warning flags and ``-Werror``
#:   (:data:`STRICT_FLAGS`); a warning is a build error of its component.
#: False only for diagnostic runs (``benchmarks/differential.py --no-interface-check``): the
#: components are built without sil.build's interface check, to see what a refusal (defect 4)
#: hides; a campaign that counts is always run with it
INTERFACE_CHECK = True
FEATURES: set[str] = {"float", "float_extremes", "multirate", "offsets", "calibrations", "lookup2d",
                      "closed_loops", "strict"}
#: the share of drawn types that are floating (with ``float``)
FLOAT_RATE = 0.15
#: the strict flags of tests/codegen (test_generated.py, test_package.py), with -Werror
STRICT_FLAGS = ("-std=c99", "-pedantic", "-Wall", "-Wextra", "-Wconversion", "-Wsign-conversion", "-Wshadow",
                "-Wcast-qual", "-Wundef", "-Werror", "-O2", "-DMBD_HOST_BUILD")


def _outputs_a_state(kind: str, args: dict) -> bool:
    """True for the blocks whose output is the raw read of one of their states."""
    return kind in ("UnitDelay", "Delay") or (kind == "DiscreteIntegrator" and args.get("method") == "forward") or \
        (kind == "RateTransition" and bool(args.get("delay")))


#: blocks whose output does not depend on their current input: the only ones feedback may enter
FEEDBACK_KINDS = ("UnitDelay", "Delay", "DiscreteIntegrator")

_INTS = ("int8", "int16", "int32", "uint8", "uint16", "uint32")
#: how often a block gets one of the awkward names below instead of ``b<n>``
AWKWARD_NAME_RATE = 0.12
#: block names the C printer must sanitize or keep apart from its own identifiers
_AWKWARD_NAMES = ("s", "in", "out", "cal", "i", "k", "x", "v", "d", "old", "int", "return", "const", "static",
                  "double", "bool", "true", "asm", "main", "init", "reserved", "held", "mbd_sat_i32", "INT32_MAX",
                  "int32_t", "uint8_t", "NULL", "a b", "a_b", "a-b", "_", "__x", "Gain", "Step", "\u00e4", "x;y",
                  "b1_x", "b2_v", "old_b1_x")


# ===================================================================== random types and values
#: how the current draw mixes floating and fixed types: "mixed" (a share of floating types),
#: "fixed" (none), "float" (only floating ones, booleans aside); set by :func:`random_spec`
_draw_mode: dict[str, str] = {"float": "fixed"}


def _rand_type(r: random.Random, allow_bool: bool = False, max_word: int = 32, allow_float: bool = True) -> DataType:
    """A random type: sfix/ufix of 4..32 bits, fraction lengths from negative to beyond the word;
    sometimes a standard integer, sometimes (if allowed) boolean; with the ``float`` feature a
    share of double and single (:data:`FLOAT_RATE`, or all of them in an all-float draw)."""
    x = r.random()
    if allow_bool and x < 0.05 and not (_draw_mode["float"] == "float" and "nan_inputs" in AVOID):
        return BOOLEAN
    if allow_float and _draw_mode["float"] == "float" or \
            (allow_float and _draw_mode["float"] == "mixed" and r.random() < FLOAT_RATE):
        return DOUBLE if r.random() < 0.65 else SINGLE
    if x < 0.15:
        t = parse_type(r.choice(_INTS))
        if t.word <= max_word:
            return t
    signed = r.random() < 0.65
    if r.random() < 0.5:
        word = r.choice((8, 16, 16, 32))
    else:
        word = r.randint(4, 32)
    word = min(word, max_word)
    y = r.random()
    if y < 0.12:
        frac = -r.randint(1, 12)
    elif y < 0.22:
        frac = word + r.randint(1, 10)
    else:
        frac = r.randint(0, word)
    return fixdt(signed, word, frac)


def _rand_numeric_type(r: random.Random) -> DataType:
    return _rand_type(r, allow_bool=False)


def _real_in(r: random.Random, t: DataType) -> float:
    """A real value exactly representable in ``t`` (small stored values more often)."""
    if t.is_bool:
        return float(r.randint(0, 1))
    if t.is_float:
        return _float_value(r, t, extremes=False)
    lo, hi = t.min_stored, t.max_stored
    if r.random() < 0.3:
        q = r.randint(max(lo, -16), min(hi, 16))
    else:
        q = r.randint(lo, hi)
    return q * 2.0 ** -t.frac


def _real_near(r: random.Random, t: DataType) -> float:
    """A value in ``t``'s range, representable or not (parameters are quantized to nearest)."""
    if t.is_bool:
        return float(r.randint(0, 1))
    if r.random() < 0.7 or t.is_float:
        return _real_in(r, t)
    v = r.uniform(t.min_real, t.max_real)
    return float(f"{v:.6g}") if t.min_real <= float(f"{v:.6g}") <= t.max_real else v


#: the awkward doubles of issue 9: +-DBL_MAX, 1e308, beyond 2**63 and 2**64, the smallest
#: subnormal and normal, +-0, +-inf and NaN
DOUBLE_EXTREMES = (1.7976931348623157e308, -1.7976931348623157e308, 1e308, -1e308, 2.0 ** 63, -(2.0 ** 63),
                   2.0 ** 64, 1e19, -1e19, 9.3e18, 3e38, 1e300, 5e-324, -5e-324, 2.2250738585072014e-308,
                   1e-310, 0.0, -0.0, math.inf, -math.inf, math.nan)
FINITE_EXTREMES = tuple(v for v in DOUBLE_EXTREMES if math.isfinite(v))


def _as_type(t: DataType, v: float) -> float:
    """``v`` rounded to ``t`` if it is single (beyond its range: +-inf, as C's conversion)."""
    from mbd.fixpt import to_single
    return v if t.word == 64 else to_single(v)


def _float_value(r: random.Random, t: DataType, extremes: bool = True, nan: bool = True) -> float:
    """A floating value of ``t``: small integers, halves and ties of binary grids, moderate and
    large magnitudes; with ``extremes`` 1 in 5 from :data:`DOUBLE_EXTREMES` (NaN only with ``nan``)."""
    x = r.random()
    if extremes and x < 0.2:
        pool = DOUBLE_EXTREMES if nan else tuple(v for v in DOUBLE_EXTREMES if not math.isnan(v))
        return _as_type(t, r.choice(pool))
    if x < 0.4:
        v = float(r.randint(-20, 20))
    elif x < 0.55:
        v = (r.randint(-2 ** 20, 2 ** 20) + 0.5) * 2.0 ** -r.randint(0, 30)  # a tie on some grid
    elif x < 0.8:
        v = float(f"{r.uniform(-1000.0, 1000.0):.6g}")
    else:
        v = r.uniform(-1.0, 1.0) * 10.0 ** r.randint(-12, 12)
    return _as_type(t, v)


def _gain_value(r: random.Random) -> float:
    """Gains as controllers have them: powers of two, negative, tiny, large, 0 and 1."""
    s = -1.0 if r.random() < 0.4 else 1.0
    x = r.random()
    if x < 0.25:
        return s * 2.0 ** r.randint(-16, 8)
    if x < 0.4:
        return s * float(f"{r.uniform(1e-7, 1e-3):.4g}")
    if x < 0.5:
        return s * float(f"{r.uniform(100.0, 1e5):.5g}")
    if x < 0.54:
        return 0.0
    if x < 0.6:
        return s
    return s * float(f"{r.uniform(0.0, 4.0):.5g}")


def _rnd(r: random.Random) -> str:
    return r.choice(ROUNDINGS)


def _ovf(r: random.Random) -> str:
    return r.choice(OVERFLOWS)


# ===================================================================== type inference (the compiler's rules)
def infer_out_type(kind: str, args: dict, in_types: Sequence[DataType | None]) -> DataType:
    """The type of the output ``y`` of a block of ``kind`` built from ``args`` whose inputs, in
    port order, have ``in_types`` (``None``, or left off the end: not known yet, as the input of a
    feedback delay that is wired later). The rule is the compiler's
    (:func:`mbd.compiler.infer_output_types` on the block :func:`build_component` makes of the spec
    entry), so the generator knows the type every signal will have and keeps no rules of its own.
    A block whose type cannot be told yet is a ``ValueError``."""
    from mbd.compiler import infer_output_types

    block = _block_of(kind, args)
    ports = [p.name for p in block.inputs]
    out = infer_output_types(block, dict(zip(ports, in_types)))
    t = out.get("y")
    if t is None:
        raise ValueError(f"a {kind} with {args} on inputs {[x.name for x in in_types]} has no output type yet")
    return t


# ===================================================================== the generator
@dataclass
class _Signal:
    name: str
    type: DataType
    rate: int


class _Draw:
    """The state of one draw: the signals so far, by rate, and which are consumed."""

    def __init__(self, r: random.Random, name: str, max_blocks: int):
        self.r = r
        self.max_blocks = max_blocks
        period = r.choice(PERIODS)
        self.rates: list[dict] = [{"period": period, "offset": 0.0}]
        self.spec: dict = {"version": SPEC_VERSION, "name": name, "period": period, "inports": [],
                           "blocks": [], "outports": [], "cal": {}}
        self.signals: list[_Signal] = []
        self.consumed: set[str] = set()
        self.pending_feedback: list[dict] = []
        self.state_out: set[str] = set()
        self.names: set[str] = set()
        #: state outputs that a delay already stores directly
        self.state_copied: set[str] = set()
        self.count = 0

    # ------------------------------------------------------------- signals
    def new_name(self) -> str:
        """``b<n>``, or now and then a name that the C printer must keep apart from its own
        identifiers (keywords, step parameters, runtime helpers, the locals and members it derives
        from other blocks' names, names that sanitize alike)."""
        self.count += 1
        r = self.r
        if r.random() < AWKWARD_NAME_RATE:
            last = self.spec["blocks"][-1]["name"] if self.spec["blocks"] else "b1"
            cand = r.choice(_AWKWARD_NAMES + (f"old_{last}", f"{last}_x", f"{last}_v", f"held_{last}_v",
                                              f"old_{last}_x", f"{last}_x1"))
            if cand not in self.names and not ("snapshot_name_clash" in AVOID and cand.startswith("old_")):
                self.names.add(cand)
                return cand
        name = f"b{self.count}"
        self.names.add(name)
        return name

    def of_rate(self, rate: int) -> list[_Signal]:
        return [s for s in self.signals if s.rate == rate]

    def pick(self, rate: int, pred: Callable[[_Signal], bool] | None = None) -> _Signal | None:
        cands = [s for s in self.of_rate(rate) if pred is None or pred(s)]
        if not cands:
            return None
        fresh = [s for s in cands if s.name not in self.consumed]
        r = self.r
        if fresh and r.random() < 0.8:
            s = r.choice(fresh)
        elif r.random() < 0.5:
            s = cands[-1 - min(int(r.expovariate(0.5)), len(cands) - 1)]  # recent signals: depth
        else:
            s = r.choice(cands)
        self.consumed.add(s.name)
        return s

    def pick_many(self, rate: int, n: int) -> list[str] | None:
        """``n`` input signals; with ``same_signal_twice`` in :data:`AVOID` distinct ones, or None
        when the rate has fewer than ``n`` signals."""
        names = [self.pick(rate).name for _ in range(n)]
        if "same_signal_twice" in AVOID:
            pool = [s.name for s in self.of_rate(rate)]
            if len(pool) < n:
                return None
            for i in range(n):
                if names[i] in names[:i]:
                    names[i] = self.r.choice([x for x in pool if x not in names])
        return names

    def sample_time(self, rate: int) -> list | None:
        if rate == 0:
            return None if self.r.random() < 0.8 else [self.rates[0]["period"], 0.0]
        rt = self.rates[rate]
        if "float_periods" not in AVOID and self.r.random() < 0.2:
            # the same rate as another block writes it: 0.3 where the RateTransition has 3 * 0.1
            return [round(rt["period"], 9), round(rt["offset"], 9)]
        return [rt["period"], rt["offset"]]

    def maybe_type(self, p_none: float = 0.35, allow_bool: bool = False) -> str | None:
        return None if self.r.random() < p_none else _rand_type(self.r, allow_bool).name

    # ------------------------------------------------------------- adding blocks
    def add(self, kind: str, args: dict, ins: list[str], rate: int, feedback: bool = False) -> _Signal:
        name = self.new_name()
        blk = {"name": name, "kind": kind, "args": args, "in": ins}
        self.spec["blocks"].append(blk)
        in_types = [self.type_of(s) for s in ins if s is not None]
        sig = _Signal(name, infer_out_type(kind, args, in_types), rate)
        self.signals.append(sig)
        if _outputs_a_state(kind, args):
            self.state_out.add(name)
        if feedback:
            self.pending_feedback.append(blk)
        return sig

    def into_state(self, src: _Signal, t: DataType, rate: int) -> _Signal:
        """The signal a UnitDelay/Delay of type ``t`` stores: ``src`` cast to ``t`` (and copied if
        it is another state's raw read, see ``AVOID``)."""
        raw = src.name in self.state_out and src.type == t
        force = raw and ("commit_reads_state" in AVOID or
                         ("state_copied_twice" in AVOID and src.name in self.state_copied))
        if raw and not force:
            self.state_copied.add(src.name)
        return self.cast(src, t, rate, force=force)

    def type_of(self, name: str) -> DataType:
        return next(s.type for s in self.signals if s.name == name)

    def cast(self, src: _Signal, t: DataType, rate: int, force: bool = False) -> _Signal:
        """``src`` itself if it has type ``t``, else a DataTypeConversion of it to ``t`` (``force``:
        even to its own type, which copies it into a var of its own)."""
        if src.type == t and not force:
            return src
        args = {"dtype": t.name, "rnd": _rnd(self.r), "ovf": _ovf(self.r)}
        st = self.sample_time(rate)
        if st is not None:
            args["sample_time"] = st
        return self.add("DataTypeConversion", args, [src.name], rate)


def _common(g: _Draw, rate: int, args: dict, modes: str = "ro") -> dict:
    if "r" in modes:
        args["rnd"] = _rnd(g.r)
    if "o" in modes:
        args["ovf"] = _ovf(g.r)
    st = g.sample_time(rate)
    if st is not None:
        args["sample_time"] = st
    return args


def _numeric_out(g: _Draw, u: _Signal, p_none: float = 0.35) -> str | None:
    """A declared output type, or None when the inherited one (``u``'s) is a number."""
    d = g.maybe_type(p_none)
    if d is None and u.type.is_bool:
        d = _rand_numeric_type(g.r).name
    return d


#: the blocks whose output is boolean: not drawn in all-float draws while ``nan_inputs`` is
#: avoided (a boolean there is inherited by Switch, MinMax... and NaNs made by inf arithmetic
#: reach its conversion to boolean, known defect 3)
_BOOLEAN_KINDS = ("RelationalOperator", "LogicalOperator", "CompareToConstant")

#: how often a Gain, DiscreteIntegrator or Constant is tunable (a calibration)
_TUNABLE_RATE = 0.3


# Each generator returns True if it added a block (False: not possible here).
def _g_gain(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate)
    args = {"k": _gain_value(r), "dtype": g.maybe_type(0.3, allow_bool=True)}
    if r.random() < 0.2:
        pt = _rand_type(r)
        args["param_type"] = pt.name
        if r.random() < 0.7:
            args["k"] = _real_in(r, pt)
    if r.random() < _TUNABLE_RATE:
        args["tunable"] = True
    g.add("Gain", _common(g, rate, args), [u.name], rate)
    return True


def _g_sum(g: _Draw, rate: int) -> bool:
    r = g.r
    n = r.choice((1, 2, 2, 2, 3, 3, 4))
    signs = "".join(r.choice("+-") for _ in range(n))
    ins = [g.pick(rate).name for _ in range(n)]
    args = {"signs": signs, "dtype": g.maybe_type(0.3)}
    if r.random() < 0.4:
        args["acc_type"] = _rand_numeric_type(r).name
    if args["dtype"] is None and g.type_of(ins[0]).is_bool:
        args["dtype"] = _rand_numeric_type(r).name
    g.add("Sum", _common(g, rate, args), ins, rate)
    return True


def _g_product(g: _Draw, rate: int) -> bool:
    r = g.r
    ops = r.choice(("**", "**", "*/", "/", "*", "***", "*/*", "/*", "**/"))
    ins = [g.pick(rate).name for _ in ops]
    args = {"ops": ops, "dtype": g.maybe_type(0.3)}
    if args["dtype"] is None and g.type_of(ins[0]).is_bool:
        args["dtype"] = _rand_numeric_type(r).name
    g.add("Product", _common(g, rate, args), ins, rate)
    return True


def _g_divide(g: _Draw, rate: int) -> bool:
    ins = [g.pick(rate).name, g.pick(rate).name]
    args = {"dtype": g.maybe_type(0.3)}
    if args["dtype"] is None and g.type_of(ins[0]).is_bool:
        args["dtype"] = _rand_numeric_type(g.r).name
    g.add("Divide", _common(g, rate, args), ins, rate)
    return True


def _g_abs(g: _Draw, rate: int) -> bool:
    u = g.pick(rate)
    g.add("Abs", _common(g, rate, {"dtype": g.maybe_type(0.4, allow_bool=True)}), [u.name], rate)
    return True


def _g_sign(g: _Draw, rate: int) -> bool:
    u = g.pick(rate)
    g.add("Sign", _common(g, rate, {"dtype": g.maybe_type(0.5, allow_bool=True)}, ""), [u.name], rate)
    return True


def _g_minmax(g: _Draw, rate: int) -> bool:
    r = g.r
    n = r.choice((1, 2, 2, 2, 3))
    ins = g.pick_many(rate, n)
    if ins is None:
        return False
    args = {"kind": r.choice(("min", "max")), "n": n, "dtype": g.maybe_type(0.4)}
    g.add("MinMax", _common(g, rate, args), ins, rate)
    return True


def _limits(r: random.Random, t: DataType, strict: bool = False) -> tuple[float, float]:
    a, b = sorted((_real_near(r, t), _real_near(r, t)))
    if strict and not a < b and t.is_float:
        a, b = a - 1.0, b + 1.0
    elif strict and not a < b:
        if b + t.eps <= t.max_real:
            b = b + t.eps
        else:
            a = a - t.eps
    return a, b


def _g_saturation(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate)
    d = _numeric_out(g, u)
    t = parse_type(d) if d else u.type
    lo, hi = _limits(r, t)
    args = {"lower": lo, "upper": hi, "dtype": d}
    g.add("Saturation", _common(g, rate, args, "r"), [u.name], rate)
    return True


def _g_deadzone(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate, lambda s: not s.type.is_bool)
    if u is None:
        return False
    lo, hi = _limits(r, u.type)
    args = {"lower": lo, "upper": hi, "dtype": g.maybe_type(0.4)}
    g.add("DeadZone", _common(g, rate, args), [u.name], rate)
    return True


def _g_switch(g: _Draw, rate: int) -> bool:
    r = g.r
    if "same_signal_twice" in AVOID:
        names = g.pick_many(rate, 3)
        if names is None:
            return False
        u1, u2, u3 = (next(s for s in g.signals if s.name == n) for n in names)
    else:
        u1, u2, u3 = g.pick(rate), g.pick(rate), g.pick(rate)
    crit = r.choice((">=", ">", "!=0", "~=0"))
    threshold = 0.0 if r.random() < 0.2 else (_real_near(r, u2.type) if not u2.type.is_bool else 0.5)
    args = {"threshold": threshold, "criterion": crit, "dtype": g.maybe_type(0.4, allow_bool=True)}
    g.add("Switch", _common(g, rate, args), [u1.name, u2.name, u3.name], rate)
    return True


def _g_relational(g: _Draw, rate: int) -> bool:
    op = g.r.choice(("==", "!=", "<", "<=", ">", ">=", "~="))
    args = {"op": op}
    st = g.sample_time(rate)
    if st is not None:
        args["sample_time"] = st
    ins = g.pick_many(rate, 2)
    if ins is None:
        return False
    g.add("RelationalOperator", args, ins, rate)
    return True


def _g_logical(g: _Draw, rate: int) -> bool:
    r = g.r
    op = r.choice(("AND", "OR", "NAND", "NOR", "XOR", "NOT"))
    n = 1 if op == "NOT" else r.choice((2, 2, 3))
    args = {"op": op, "n": n}
    st = g.sample_time(rate)
    if st is not None:
        args["sample_time"] = st
    ins = g.pick_many(rate, n)
    if ins is None:
        return False
    g.add("LogicalOperator", args, ins, rate)
    return True


def _g_compare(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate)
    t = u.type
    x = r.random()
    if x < 0.6:
        c = _real_near(r, t)
    elif x < 0.8:
        c = _real_in(r, t) + t.eps / 3          # off the input's grid
    elif t.is_float:
        c = r.choice(FINITE_EXTREMES)
    else:
        c = (t.max_real if r.random() < 0.5 else t.min_real) * r.choice((1.5, 2.0, -1.0))  # out of range
    args = {"op": r.choice(("==", "!=", "<", "<=", ">", ">=")), "constant": c}
    st = g.sample_time(rate)
    if st is not None:
        args["sample_time"] = st
    g.add("CompareToConstant", args, [u.name], rate)
    return True


def _g_dtc(g: _Draw, rate: int) -> bool:
    u = g.pick(rate)
    args = {"dtype": _rand_type(g.r, allow_bool=True).name}
    g.add("DataTypeConversion", _common(g, rate, args), [u.name], rate)
    return True


def _breakpoints(r: random.Random, bpt: DataType, n: int) -> list[float] | None:
    """``n`` (or fewer) strictly increasing breakpoints representable in ``bpt``; None if < 2."""
    if bpt.is_float:
        pts = sorted({_float_value(r, bpt, extremes=False) for _ in range(n)})
        if r.random() < 0.1 and pts:  # now and then a huge span
            pts = sorted(set(pts) | {_as_type(bpt, -1e300 if r.random() < 0.5 else 1e300)})
        return pts if len(pts) >= 2 else None
    span = bpt.max_stored - bpt.min_stored + 1
    n = min(n, span)
    if r.random() < 0.2 and span > 4 * n:
        # clustered: a few LSBs apart anywhere in the range, often at its ends. With an input finer
        # than the breakpoints the common grid then lies far beyond the segment widths (the C
        # must subtract grid values before narrowing them to the small working type)
        step = r.choice((1, 1, 2, 3))
        top = bpt.max_stored - step * (n - 1)
        first = r.choice((bpt.min_stored, top, r.randint(bpt.min_stored, top)))
        return [(first + step * i) * 2.0 ** -bpt.frac for i in range(n)]
    stored = sorted(r.sample(range(bpt.min_stored, bpt.max_stored + 1), n)) if span < 10 ** 6 else \
        sorted({r.randint(bpt.min_stored, bpt.max_stored) for _ in range(n)})
    if len(stored) < 2:
        return None
    return [q * 2.0 ** -bpt.frac for q in stored]


def _coarse_breakpoint_type(r: random.Random, u: DataType) -> DataType | None:
    """Now and then (for a fixed-point input) a breakpoint type of the input's word, coarser by
    1..24 bits: the input's grid is then finer than the breakpoints', and clustered breakpoints
    put grid values far beyond the segment widths (see :func:`_breakpoints`)."""
    if u.is_fixed and not u.is_bool and r.random() < 0.15:
        return fixdt(u.signed, u.word, u.frac - r.randint(1, 24))
    return None


def _lookup_breakpoints(r: random.Random, bpt: DataType, u: DataType, coarse: bool, n: int) -> list[float] | None:
    """Breakpoints for an input of type ``u``. With ``coarse`` breakpoints (coarser than ``u`` by
    ``c`` bits), half the time a few LSBs apart around ``±2^(31 - c)`` stored: on the input's grid
    they straddle ``±2^31`` while the segments stay a few LSBs wide, so the grid needs 64 bits and
    the working type only 32 (review: the C narrowed grid values before subtracting them)."""
    c = u.frac - bpt.frac if coarse else 0
    k = 31 - c
    if coarse and r.random() < 0.5 and 0 <= k < bpt.word - (1 if bpt.signed else 0):
        step = r.choice((1, 2, 3))
        pivot = (1 << k) if not bpt.signed or r.random() < 0.5 else -(1 << k)
        first = pivot - step * (n // 2)
        stored = [first + step * i for i in range(n)]
        if bpt.min_stored <= stored[0] and stored[-1] <= bpt.max_stored:
            return [q * 2.0 ** -bpt.frac for q in stored]
    return _breakpoints(r, bpt, n)


def _g_lookup(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate)
    coarse = _coarse_breakpoint_type(r, u.type)
    bp_type = coarse or (None if (r.random() < 0.6 and not u.type.is_bool) else _rand_numeric_type(r))
    bps = _lookup_breakpoints(r, bp_type or u.type, u.type, coarse is not None, r.randint(2, 6))
    if bps is None:
        return False
    # a narrow table beside coarse breakpoints keeps the working type at 32 bits
    table_type = fixdt(True, 8, 0) if coarse else (None if r.random() < 0.5 else _rand_numeric_type(r))
    dtype = None if coarse or r.random() < 0.4 else _rand_numeric_type(r)
    out = dtype or table_type or u.type
    if out.is_bool:
        dtype = _rand_numeric_type(r)
        out = dtype
    tt = table_type or out
    table = [_real_near(r, tt) for _ in bps]
    args = {"breakpoints": bps, "table": table, "bp_type": bp_type.name if bp_type else None,
            "table_type": table_type.name if table_type else None, "dtype": dtype.name if dtype else None}
    g.add("Lookup1D", _common(g, rate, args, "r"), [u.name], rate)
    return True


def _g_lookup2d(g: _Draw, rate: int) -> bool:
    r = g.r
    if "lookup2d" not in FEATURES or "lookup2d" in AVOID:
        return False
    u1, u2 = g.pick(rate), g.pick(rate)
    types = []
    coarse = []
    for u in (u1, u2):
        c = _coarse_breakpoint_type(r, u.type)
        coarse.append(c is not None)
        types.append(c or (None if (r.random() < 0.6 and not u.type.is_bool) else _rand_numeric_type(r)))
    bpx = _lookup_breakpoints(r, types[0] or u1.type, u1.type, coarse[0], r.randint(2, 4))
    bpy = _lookup_breakpoints(r, types[1] or u2.type, u2.type, coarse[1], r.randint(2, 4))
    if bpx is None or bpy is None:
        return False
    table_type = fixdt(True, 8, 0) if any(coarse) else (None if r.random() < 0.4 else _rand_numeric_type(r))
    dtype = None if (any(coarse) or r.random() < 0.4) and table_type is not None else _rand_numeric_type(r)
    tt = table_type or dtype
    table = [[_real_near(r, tt) for _ in bpy] for _ in bpx]
    args = {"bpx": bpx, "bpy": bpy, "table": table, "bpx_type": types[0].name if types[0] else None,
            "bpy_type": types[1].name if types[1] else None,
            "table_type": table_type.name if table_type else None, "dtype": dtype.name if dtype else None}
    g.add("Lookup2D", _common(g, rate, args, "r"), [u1.name, u2.name], rate)
    return True


def _state_type(g: _Draw, u: _Signal | None, feedback: bool) -> DataType:
    if feedback or u is None or g.r.random() < 0.5:
        return _rand_type(g.r, allow_bool=g.r.random() < 0.1)
    return u.type


def _g_unit_delay(g: _Draw, rate: int) -> bool:
    r = g.r
    feedback = r.random() < 0.35
    u = None if feedback else g.pick(rate)
    t = _state_type(g, u, feedback)
    if u is not None:
        u = g.into_state(u, t, rate)
    args = {"initial": _real_in(r, t), "dtype": t.name if (feedback or r.random() < 0.7) else None}
    st = g.sample_time(rate)
    if st is not None:
        args["sample_time"] = st
    g.add("UnitDelay", args, [u.name if u else None], rate, feedback=feedback)
    return True


def _g_delay(g: _Draw, rate: int) -> bool:
    r = g.r
    feedback = r.random() < 0.35
    u = None if feedback else g.pick(rate)
    t = _state_type(g, u, feedback)
    if u is not None:
        u = g.into_state(u, t, rate)
    n = 1 if "commit_reads_state" in AVOID else r.randint(1, 4)
    args = {"n": n, "initial": _real_in(r, t),
            "dtype": t.name if (feedback or r.random() < 0.7) else None}
    st = g.sample_time(rate)
    if st is not None:
        args["sample_time"] = st
    g.add("Delay", args, [u.name if u else None], rate, feedback=feedback)
    return True


def _period(g: _Draw, rate: int) -> float:
    return g.rates[rate]["period"]


def _g_integrator(g: _Draw, rate: int) -> bool:
    r = g.r
    method = "forward" if r.random() < 0.6 else "backward"
    feedback = method == "forward" and r.random() < 0.35
    u = None if feedback else g.pick(rate)
    d = _rand_numeric_type(r) if (feedback or r.random() < 0.7 or u.type.is_bool) else None
    t = d or u.type
    args: dict[str, Any] = {"gain": _gain_value(r) if r.random() < 0.5 else float(f"{r.uniform(-50, 50):.4g}"),
                            "method": method, "dtype": d.name if d else None}
    if r.random() < 0.5:
        lo, hi = _limits(r, t, strict=True)
        which = r.random()
        args["lower"] = lo if which < 0.7 else None
        args["upper"] = hi if which > 0.3 else None
        a = args["lower"] if args["lower"] is not None else t.min_real
        b = args["upper"] if args["upper"] is not None else t.max_real
        lo_q, hi_q = (math.ceil(a * 2.0 ** t.frac), math.floor(b * 2.0 ** t.frac)) if a <= b else (0, 0)
        if t.is_float:  # limits off the integers (0.3 and 0.7): a value between them
            args["initial"] = a if a <= b else 0.0
        else:
            args["initial"] = (r.randint(lo_q, hi_q) if lo_q <= hi_q else lo_q) * 2.0 ** -t.frac
    else:
        args["initial"] = _real_in(r, t)
    if r.random() < 0.2:
        pt = _rand_type(r)
        args["param_type"] = pt.name
    if r.random() < _TUNABLE_RATE:
        args["tunable"] = True
    _common(g, rate, args)
    g.add("DiscreteIntegrator", args, [u.name if u else None], rate, feedback=feedback)
    return True


def _g_rate_limiter(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate)
    d = _numeric_out(g, u)
    t = parse_type(d) if d else u.type
    ts = _period(g, rate)
    if t.is_float:
        rising = float(f"{r.uniform(0.01, 1000.0):.4g}") if r.random() < 0.9 else 0.0
        falling = -float(f"{r.uniform(0.01, 1000.0):.4g}") if r.random() < 0.9 else 0.0
        args = {"rising": rising, "falling": falling, "initial": _real_in(r, t), "dtype": d}
        g.add("RateLimiter", _common(g, rate, args, "r"), [u.name], rate)
        return True
    top = max(1, min(t.max_stored, 1 << 20) // 4)
    rising = r.randint(1, top) * t.eps / ts if r.random() < 0.9 else 0.0
    if t.signed:
        falling = -r.randint(1, top) * t.eps / ts if r.random() < 0.9 else 0.0
    else:
        falling = 0.0 if r.random() < 0.95 else -t.eps / ts
    args = {"rising": rising, "falling": falling, "initial": _real_in(r, t), "dtype": d}
    g.add("RateLimiter", _common(g, rate, args, "r"), [u.name], rate)
    return True


def _g_relay(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate)
    d = g.maybe_type(0.4, allow_bool=True)
    t = parse_type(d) if d else u.type
    off, on = sorted((_real_near(r, u.type), _real_near(r, u.type)))
    args = {"on_point": on, "off_point": off, "on_value": _real_in(r, t), "off_value": _real_in(r, t), "dtype": d}
    st = g.sample_time(rate)
    if st is not None:
        args["sample_time"] = st
    g.add("Relay", args, [u.name], rate)
    return True


def _coefs(r: random.Random, n: int, scale: float) -> list[float]:
    return [0.0 if r.random() < 0.15 else float(f"{r.uniform(-scale, scale):.4g}") for _ in range(n)]


def _linear_types(g: _Draw, args: dict) -> None:
    r = g.r
    args["dtype"] = _rand_numeric_type(r).name
    if r.random() < 0.5:
        args["state_type"] = _rand_numeric_type(r).name
    if r.random() < 0.3:
        args["coef_type"] = _rand_numeric_type(r).name
    if r.random() < 0.5:
        args["acc_type"] = _rand_numeric_type(r).name


def _g_tf(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate)
    order = r.randint(1, 2)
    den = [1.0 if r.random() < 0.8 else float(f"{r.uniform(0.5, 2):.3g}")] + _coefs(r, order, 0.9)
    num = _coefs(r, r.randint(1, order + 1), 2.0)
    if not any(num):
        num[0] = 1.0
    args = {"num": num, "den": den, "variable": r.choice(("z", "z", "z^-1"))}
    _linear_types(g, args)
    g.add("DiscreteTransferFunction", _common(g, rate, args), [u.name], rate)
    return True


def _g_ss(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate)
    n = r.randint(1, 2)
    A = [_coefs(r, n, 0.7) for _ in range(n)]
    Bm = [[c] for c in _coefs(r, n, 1.5)]
    C = [_coefs(r, n, 1.5)]
    D = [[0.0 if r.random() < 0.5 else float(f"{r.uniform(-1, 1):.3g}")]]
    args = {"A": A, "B": Bm, "C": C, "D": D}
    _linear_types(g, args)
    g.add("DiscreteStateSpace", _common(g, rate, args), [u.name], rate)
    return True


def _g_pid(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate)
    d = _rand_numeric_type(r) if (r.random() < 0.7 or u.type.is_bool) else None
    t = d or u.type
    ts = _period(g, rate)
    args: dict[str, Any] = {"kp": float(f"{r.uniform(-3, 5):.4g}"),
                            "ki": 0.0 if r.random() < 0.3 else float(f"{r.uniform(0, 20):.4g}"),
                            "kd": 0.0 if r.random() < 0.5 else float(f"{r.uniform(0, 0.5):.4g}"),
                            "n": float(f"{r.uniform(0.05, 1.9) / ts:.4g}"),
                            "dtype": d.name if d else None}
    if r.random() < 0.5:
        lo, hi = _limits(r, t, strict=True)
        args["lower"], args["upper"] = lo, hi
        args["anti_windup"] = r.choice(("none", "back_calculation", "clamping"))
        if args["anti_windup"] == "back_calculation":
            args["kb"] = float(f"{r.uniform(0.1, 10):.3g}")
    if r.random() < 0.3:
        args["acc_type"] = _rand_numeric_type(r).name
    _common(g, rate, args)
    g.add("DiscretePID", args, [u.name], rate)
    return True


def _g_zoh(g: _Draw, rate: int) -> bool:
    u = g.pick(rate)
    st = [g.rates[rate]["period"], g.rates[rate]["offset"]] if (rate or g.r.random() < 0.5) else None
    g.add("ZeroOrderHold", {"sample_time": st}, [u.name], rate)
    return True


def _g_quantizer(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate, lambda s: not s.type.is_bool)
    if u is None:
        return False
    q = u.type.eps * r.choice((1, 2, 3, 0.75, 1.5, 4, 16, 256, 1000.0)) if not u.type.is_float else \
        r.choice((0.5, 0.1, 1.0, 2.0 ** -8, 3.0, 1e-6))
    args = {"interval": q, "dtype": g.maybe_type(0.5)}
    if r.random() < 0.2:
        args["param_type"] = fixdt(False, r.choice((8, 16, 32)), r.randint(-4, 40)).name
    g.add("Quantizer", _common(g, rate, args), [u.name], rate)
    return True


def _g_constant(g: _Draw, rate: int) -> bool:
    r = g.r
    t = _rand_type(r, allow_bool=True)
    args: dict[str, Any] = {"value": _real_near(r, t), "dtype": t.name}
    if r.random() < _TUNABLE_RATE:
        args["tunable"] = True
    if rate:
        args["sample_time"] = [g.rates[rate]["period"], g.rates[rate]["offset"]]
    g.add("Constant", args, [], rate)
    return True


def _ticks(g: _Draw, i: int) -> tuple[int, int]:
    """(period, offset) of rate ``i`` in periods of the component's rate."""
    p0 = g.rates[0]["period"]
    return round(g.rates[i]["period"] / p0), round(g.rates[i]["offset"] / p0)


def _new_rate(g: _Draw) -> int:
    """A new slower rate: a multiple of the component's period, with an offset now and then
    (``offsets``), sometimes a multiple of a slower rate with an offset, with the same offset (so
    that a ``delay=True`` transition between them is allowed). Periods are ``p0 * m`` as a user
    writes them (``3 * 0.1`` is not ``0.3``) unless ``float_periods`` is in :data:`AVOID`."""
    r = g.r
    p0 = g.rates[0]["period"]
    offset_rates = [i for i in range(1, len(g.rates)) if g.rates[i]["offset"]]
    if offset_rates and r.random() < 0.5:
        base = r.choice(offset_rates)
        m = _ticks(g, base)[0] * r.randint(2, 3)
        offset = g.rates[base]["offset"]
    else:
        m = r.randint(2, 6)
        offset = r.randint(1, m - 1) * p0 if ("offsets" in FEATURES and r.random() < 0.5) else 0.0
    period = p0 * m
    if "float_periods" in AVOID or r.random() < 0.5:
        period, offset = round(period, 9), round(offset, 9)
    g.rates.append({"period": period, "offset": offset})
    return len(g.rates) - 1


def _g_rate_transition(g: _Draw, rate: int) -> bool:
    """Fast to a slower rate (sample and hold), or a slow rate to a faster one (hold, or with
    ``delay=True`` a one-slow-period delay, which RateTransition allows between rates of the same
    offset only). Rates are related when one's period is a multiple of the other's."""
    r = g.r
    if "multirate" not in FEATURES or "multirate_held" in AVOID:
        return False
    have = [i for i in range(len(g.rates)) if g.of_rate(i)]
    src = r.choice(have[1:]) if len(have) > 1 and r.random() < 0.6 else r.choice(have)
    sp, so = _ticks(g, src)
    faster = [i for i in range(len(g.rates)) if i != src and sp % _ticks(g, i)[0] == 0
              and _ticks(g, i)[0] < sp]
    if faster and r.random() < 0.7:
        dst = r.choice(faster)
        u = g.pick(src)
        if dst == 0 and r.random() < 0.5:
            args: dict[str, Any] = {"sample_time": None}
        else:
            args = {"sample_time": [g.rates[dst]["period"], g.rates[dst]["offset"]]}
        if _ticks(g, dst)[1] == so and r.random() < 0.6:
            args["delay"] = True
            args["initial"] = _real_in(r, u.type)
        g.add("RateTransition", args, [u.name], dst)
        return True
    slower = [i for i in range(1, len(g.rates)) if _ticks(g, i)[0] % sp == 0 and _ticks(g, i)[0] > sp]
    if len(g.rates) < 4 and (not slower or r.random() < 0.4):
        dst = _new_rate(g)
        if _ticks(g, dst)[0] % sp:
            dst = 0 if src else dst
    elif slower:
        dst = r.choice(slower)
    else:
        return False
    if dst == src or _ticks(g, dst)[0] % sp:
        return False
    u = g.pick(src)
    g.add("RateTransition", {"sample_time": [g.rates[dst]["period"], g.rates[dst]["offset"]]}, [u.name], dst)
    return True


#: kind -> (generator, weight)
GENERATORS: dict[str, tuple[Callable[[_Draw, int], bool], float]] = {
    "Gain": (_g_gain, 8), "Sum": (_g_sum, 8), "Product": (_g_product, 5), "Divide": (_g_divide, 4),
    "Abs": (_g_abs, 3), "Sign": (_g_sign, 1.5), "MinMax": (_g_minmax, 4), "Saturation": (_g_saturation, 4),
    "DeadZone": (_g_deadzone, 3), "Switch": (_g_switch, 4), "RelationalOperator": (_g_relational, 3),
    "LogicalOperator": (_g_logical, 2.5), "CompareToConstant": (_g_compare, 3),
    "DataTypeConversion": (_g_dtc, 5), "Lookup1D": (_g_lookup, 3.5), "UnitDelay": (_g_unit_delay, 5),
    "Delay": (_g_delay, 3), "DiscreteIntegrator": (_g_integrator, 4.5), "RateLimiter": (_g_rate_limiter, 3),
    "Relay": (_g_relay, 3), "DiscreteTransferFunction": (_g_tf, 3), "DiscreteStateSpace": (_g_ss, 1.5),
    "DiscretePID": (_g_pid, 2), "ZeroOrderHold": (_g_zoh, 1), "Quantizer": (_g_quantizer, 1.5),
    "Constant": (_g_constant, 1.5), "RateTransition": (_g_rate_transition, 7), "Lookup2D": (_g_lookup2d, 2.5),
}


def random_spec(rng: "random.Random | Any", max_blocks: int = 12, name: str = "fuzz") -> dict:
    """One random diagram as a spec (not yet validated: see :func:`random_component`)."""
    r = _as_random(rng)
    if "float" not in FEATURES:
        _draw_mode["float"] = "fixed"
    elif "mixed_float_fixed" in AVOID:
        _draw_mode["float"] = "float" if r.random() < 0.3 else "fixed"
    else:
        _draw_mode["float"] = "mixed"
    g = _Draw(r, name, max_blocks)
    for i in range(r.randint(1, 4)):
        t = _rand_type(r, allow_bool=r.random() < 0.3)
        g.spec["inports"].append({"name": f"in{i + 1}", "type": t.name})
        g.signals.append(_Signal(f"in{i + 1}", t, 0))
    kinds = list(GENERATORS)
    weights = [GENERATORS[k][1] for k in kinds]
    target = r.randint(1, max_blocks)
    guard = 0
    while g.count < target and guard < 10 * max_blocks:
        guard += 1
        kind = r.choices(kinds, weights)[0]
        if kind in _BOOLEAN_KINDS and _draw_mode["float"] == "float" and "nan_inputs" in AVOID:
            continue
        rate = 0
        slow = [i for i in range(1, len(g.rates)) if g.of_rate(i)]
        if slow and kind != "RateTransition" and r.random() < 0.4:
            rate = r.choice(slow)
        GENERATORS[kind][0](g, rate)
    # feedback: the input of a delay from any signal of its rate, earlier or later (or itself)
    for blk in g.pending_feedback:
        rate = next(s.rate for s in g.signals if s.name == blk["name"])
        src = r.choice(g.of_rate(rate))
        g.consumed.add(src.name)
        if blk["kind"] != "DiscreteIntegrator":
            src = g.into_state(src, parse_type(blk["args"]["dtype"]), rate)
        blk["in"] = [src.name]
    # slow signals nobody reads go back to the component's rate, so that the outports see them
    # (with dead_blocks in AVOID: every signal no block reads, by the wiring)
    for i in range(1, len(g.rates)):
        if "dead_blocks" in AVOID:
            wired = {x for b in g.spec["blocks"] for x in b["in"]}
            unread = [s for s in g.of_rate(i) if s.name not in wired]
        else:
            unread = [s for s in g.of_rate(i) if s.name not in g.consumed]
        if "dead_blocks" in AVOID:
            back = unread
        else:
            back = unread[-1:] if r.random() < 0.8 else []
        for u in back:
            g.consumed.add(u.name)
            g.add("RateTransition", {"sample_time": None}, [u.name], 0)
    # 1-3 typed outports, reading unread signals first
    fast = [s for s in g.of_rate(0)]
    unread = [s for s in fast if s.name not in g.consumed and not s.name.startswith("in")]
    if "dead_blocks" in AVOID:
        wired = {x for b in g.spec["blocks"] for x in b["in"]}
        unread = [s for s in fast if s.name not in wired and not any(ip["name"] == s.name
                                                                     for ip in g.spec["inports"])]
    count = r.randint(1, 3)
    if "dead_blocks" in AVOID:
        count = max(count, len(unread))
    for j in range(count):
        if unread:
            src = unread.pop()
        else:
            src = r.choice(fast)
        t = src.type if r.random() < 0.5 else _rand_type(r, allow_bool=True)
        src = g.cast(src, t, 0)
        g.spec["outports"].append({"name": f"y{j + 1}", "type": t.name, "src": src.name})
    return g.spec


def _as_random(rng: Any) -> random.Random:
    if isinstance(rng, random.Random):
        return rng
    if isinstance(rng, (int, str)):
        return random.Random(rng)
    if hasattr(rng, "integers"):  # a numpy Generator
        return random.Random(int(rng.integers(0, 2 ** 63)))
    raise TypeError(f"expected a random.Random, a numpy Generator or a seed, got {rng!r}")


# ===================================================================== spec -> component
def _block_of(kind: str, args: dict) -> Any:
    cls = getattr(B, kind)
    kw = {k: v for k, v in args.items() if v is not None}
    if "sample_time" in kw and isinstance(kw["sample_time"], list):
        kw["sample_time"] = tuple(kw["sample_time"])
    return cls(**kw)


def build_component(spec: dict) -> Any:
    """The :class:`~mbd.diagram.Component` a spec describes (exactly: no choice is made here)."""
    from mbd.diagram import Component

    c = Component(spec["name"], spec["period"])
    refs: dict[str, Any] = {}
    for ip in spec["inports"]:
        refs[ip["name"]] = c.inport(ip["name"], ip["type"])
    made = []
    for b in spec["blocks"]:
        blk = c.add(_block_of(b["kind"], b["args"]), b["name"])
        refs[b["name"]] = blk
        made.append((b, blk))
    for b, blk in made:
        ports = [p.name for p in blk.inputs]
        if len(ports) != len(b["in"]):
            raise ValueError(f"spec block {b['name']}: {len(b['in'])} inputs wired, the block has {ports}")
        for port, src in zip(ports, b["in"]):
            c.connect(refs[src], blk.inp[port])
    for op in spec["outports"]:
        o = c.outport(op["name"], op["type"])
        c.connect(refs[op["src"]], o)
    return c


def _fuzz_profile(name: str = "host"):
    from codegen.profiles import HOST_X86_64
    if name == "host":
        return HOST_X86_64
    if name == "host_logical_shift":
        # the same host without the assumption that >> of a negative value is arithmetic: the
        # runtime's portable shift path (the code itself is the same for every profile)
        return dataclasses.replace(HOST_X86_64, name="host_logical_shift", arithmetic_shift=False)
    if name == "host_narrow":
        # the host without int64_t in the generated code: wide intermediates through mbd_wide
        return dataclasses.replace(HOST_X86_64, name="host_narrow", has_int64=False)
    raise ValueError(f"unknown fuzz profile {name!r}")


class Rejected(Exception):
    """A drawn diagram the toolchain rightly refuses (``reason``: ``codegen`` or ``parameter``)."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


#: CodegenError messages of refusals a valid generator must expect (the C cannot hold the
#: arithmetic); any other CodegenError is a gap of the C printer: the draw is kept and fails its
#: build (a ``build_error`` of its component), so that such gaps are counted, not hidden
_EXPECTED_REFUSALS = ("needs more than 64 bits", "bits, more than 64", "more than the runtime's", "no C type holds",
                      "with a boolean output is not printed")


def migrate(spec: dict) -> dict:
    """``spec`` as a spec of :data:`SPEC_VERSION` (a copy if it had to change). Version 1 had no
    ``cal`` (the default calibrations)."""
    v = spec.get("version", 1)
    if v == SPEC_VERSION and "cal" in spec:
        return spec
    if v > SPEC_VERSION:
        raise ValueError(f"spec {spec.get('name')!r}: version {v} is newer than this generator's {SPEC_VERSION}")
    spec = copy.deepcopy(spec)
    spec.setdefault("cal", {})
    spec["version"] = SPEC_VERSION
    return spec


def validate(spec: dict) -> tuple[Any, Any]:
    """``(component, program)`` of a spec that the toolchain accepts, or :class:`Rejected`.

    Refusals that a valid generator must expect -- a CodegenError for an intermediate wider than
    64 bits and the like (:data:`_EXPECTED_REFUSALS`) or a ParameterError (an unrepresentable
    parameter) -- are ``Rejected("codegen" | "parameter")``; another CodegenError (a block the C
    printer does not print) is ``Rejected("unprinted")``, which :func:`random_valid_spec` keeps as
    a draw that fails its build; any other :class:`~mbd.errors.MbdError` is
    ``Rejected("generator:<Error>")`` (the generator drew a diagram it meant to be valid: its own
    defect, counted apart). Anything else -- an exception that is not an MbdError -- propagates:
    that is a toolchain crash. A ``cal`` value that does not name a calibration of the program is
    ``Rejected("generator:cal")``."""
    from codegen.cprint import print_component
    from mbd.compiler import component_interface

    spec = migrate(spec)
    try:
        comp = build_component(spec)
        program = component_interface(comp, "fixed").program
    except CodegenError as e:
        raise Rejected("codegen", str(e)) from None
    except ParameterError as e:
        raise Rejected("parameter", str(e)) from None
    except MbdError as e:
        raise Rejected(f"generator:{type(e).__name__}", str(e)) from None
    unknown = set(spec["cal"]) - {prm.name for prm in program.params}
    if unknown:
        raise Rejected("generator:cal", f"cal names no calibration of the program: {sorted(unknown)}")
    try:
        print_component(program, _fuzz_profile(), comp_path=comp.path)
    except CodegenError as e:
        if any(m in str(e) for m in _EXPECTED_REFUSALS):
            raise Rejected("codegen", str(e)) from None
        raise Rejected("unprinted", str(e)) from None
    return comp, program


def _cal_value(r: random.Random, t: DataType) -> Any:
    """A stored calibration value of ``t``: type extremes (min, max, 0, +-1) 2 times in 5, else
    uniform; floating ones finite (the extremes of :data:`FINITE_EXTREMES` included)."""
    if t.is_bool:
        return r.randint(0, 1)
    if t.is_float:
        return _float_value(r, t, extremes=True, nan=False)
    lo, hi = t.min_stored, t.max_stored
    if r.random() < 0.4:
        return r.choice(sorted({lo, hi, 0, max(lo, -1), min(hi, 1)}))
    return r.randint(lo, hi)


def draw_calibrations(r: random.Random, program: Any) -> dict:
    """Non-default stored values for some calibrations of ``program`` (``{name: stored}``)."""
    cal = {}
    for prm in program.params:
        if r.random() < 0.6:
            v = _cal_value(r, prm.type)
            if isinstance(v, float) and not math.isfinite(v):
                continue  # a single beyond its range: not a value a calibration tool writes
            cal[prm.name] = v
    return cal


def random_valid_spec(rng: Any, max_blocks: int = 12, name: str = "fuzz",
                      rejected: Counter | None = None, max_tries: int = 500) -> dict:
    """Draw specs until the toolchain accepts one; every refusal is counted in ``rejected``
    (``unprinted`` draws are counted there too, and kept). With the ``calibrations`` feature half
    the draws with calibrations get non-default values for some (spec field ``cal``)."""
    r = _as_random(rng)
    for _ in range(max_tries):
        spec = random_spec(r, max_blocks, name)
        try:
            comp, program = validate(spec)
        except Rejected as e:
            if rejected is not None:
                rejected[e.reason] += 1
            if e.reason == "unprinted":
                return spec
            continue
        if "calibrations" in FEATURES and program.params and r.random() < 0.8:
            spec["cal"] = draw_calibrations(r, program)
        return spec
    raise RuntimeError(f"no valid diagram in {max_tries} draws")


def random_component(rng: Any, max_blocks: int = 12, name: str = "fuzz", rejected: Counter | None = None):
    """A random valid controller component; its spec is ``component.fuzz_spec``. Draws the
    toolchain refuses (CodegenError, ParameterError) are redrawn and counted in ``rejected``."""
    spec = random_valid_spec(rng, max_blocks, name, rejected)
    comp = build_component(spec)
    comp.fuzz_spec = spec
    return comp


# ===================================================================== stepping C against MIL-fixed
@dataclass
class Result:
    """The check of one component.

    ``status``: ``ok``, ``mismatch`` (C and MIL-fixed differ: ``divergence`` says where first),
    ``sanitizer`` (UBSan reported undefined behaviour: ``message`` holds the report), ``error`` (an
    exception in the toolchain or the harness), ``build_error`` (generation or compilation
    failed), ``timeout``."""

    name: str
    status: str
    steps: int = 0
    compared: int = 0
    blocks: int = 0
    divergence: dict | None = None
    message: str = ""
    spec: dict | None = None
    seed: int = 0

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def describe(self) -> str:
        if self.ok:
            return f"{self.name}: ok ({self.steps} steps, {self.compared} values)"
        if self.divergence:
            d = self.divergence
            return (f"{self.name}: {self.status} at step {d['step']}, rate {d['rate']}, {d['what']} {d['signal']}: "
                    f"C {d['c']} vs MIL {d['mil']}" + (f" (type {d['type']})" if d.get("type") else ""))
        return f"{self.name}: {self.status}: {self.message.strip()[-2000:]}"


def _tick_plan(code: Any) -> list[tuple[int, int]]:
    """(period, offset) of every rate in base ticks, the base tick being the gcd of them all."""
    vals = [Fraction(str(v)) for r in code.rates for v in (r.period, r.offset) if v]
    base = vals[0]
    for v in vals[1:]:
        base = Fraction(math.gcd(base.numerator * v.denominator, v.numerator * base.denominator),
                        base.denominator * v.denominator)
    return [(int(Fraction(str(r.period)) / base), int(Fraction(str(r.offset)) / base)) for r in code.rates]


def _input_columns(program: Any, steps: int, seed: int) -> dict[str, list[int]]:
    """Random stored values per inport: uniform over the type, with 5% extremes (min, max, 0, +-1),
    10% rounding ties (a uniform value whose low ``k`` bits are ``10...0``, for a random ``k``: with
    uniform values alone a tie of a shift by ``k`` bits has probability ``2**-k``) and 5% small
    values (-8..8). Every column and every kind of draw has its own stream (from ``seed``, the
    inport's position and the kind), so the first ``k`` values do not depend on ``steps``: a
    failure at step ``k`` fails again when it is replayed (or shrunk) for ``k + 1`` steps."""
    import numpy as np

    cols = {}
    for j, (name, v, _) in enumerate(program.inputs):
        g = [np.random.default_rng([seed, j, kind]) for kind in range(5)]
        t = v.type
        if t.is_float:
            cols[name] = _float_column(g[0], t, steps)
            continue
        lo, hi = t.min_stored, t.max_stored
        col = g[0].integers(lo, hi + 1, size=steps, dtype=np.int64)
        kind = g[1].random(steps)
        extremes = np.array(sorted({lo, hi, 0, max(lo, -1), min(hi, 1)}), dtype=np.int64)
        mask = kind < 0.05
        col[mask] = extremes[g[2].integers(0, len(extremes), size=steps)][mask]
        if t.word > 2:
            mask = (kind >= 0.05) & (kind < 0.15)
            k = g[3].integers(1, t.word, size=steps, dtype=np.int64)
            tied = (col >> k << k) | (np.int64(1) << (k - 1))
            col[mask] = np.clip(tied, lo, hi)[mask]
            mask = (kind >= 0.15) & (kind < 0.2)
            col[mask] = np.clip(g[4].integers(-8, 9, size=steps, dtype=np.int64), lo, hi)[mask]
        cols[name] = col.tolist()
    return cols


def _float_column(rng: Any, t: DataType, steps: int) -> list[float]:
    """Floating inport values: moderate magnitudes, small integers and binary ties; with
    ``float_extremes`` 15% of the steps from :data:`DOUBLE_EXTREMES` (no NaN with ``nan_inputs``
    in :data:`AVOID`), rounded to single for a single inport."""
    r = random.Random(int(rng.integers(0, 2 ** 62)))
    pool = DOUBLE_EXTREMES if "nan_inputs" not in AVOID else tuple(v for v in DOUBLE_EXTREMES if not math.isnan(v))
    out = []
    for _ in range(steps):
        if "float_extremes" in FEATURES and r.random() < 0.15:
            out.append(_as_type(t, r.choice(pool)))
        else:
            out.append(_float_value(r, t, extremes=False))
    return out


def _same(c: Any, mil: Any) -> bool:
    """C and MIL-fixed agree: integers by value, floats by bit pattern (so -0.0 is not 0.0), and
    two NaNs are equal whatever their payloads and signs (C and Python make NaNs their own ways;
    the toolchain promises a NaN, not its bits)."""
    if isinstance(c, float) or isinstance(mil, float):
        c, mil = float(c), float(mil)
        if math.isnan(c) or math.isnan(mil):
            return math.isnan(c) and math.isnan(mil)
        return _F64.pack(c) == _F64.pack(mil)
    return c == mil


_F64 = struct.Struct("<d")


def apply_calibrations(program: Any, cal: dict) -> Any:
    """``program`` with the stored values of the calibrations named in ``cal`` replaced (in place),
    so that MIL-fixed -- which binds calibrations as constants -- runs with the values written into
    the C calibration struct."""
    if not cal:
        return program
    for c in program.blocks:
        for ops in (c.output_ops, c.update_ops):
            for i, op in enumerate(ops):
                if op.kind == "param" and op.attrs["param"].name in cal:
                    prm = op.attrs["param"]  # op attrs are immutable: replace the op
                    new = dataclasses.replace(prm, stored=_stored_cal(prm.type, cal[prm.name]))
                    ops[i] = dataclasses.replace(op, attrs={**op.attrs, "param": new})
    return program


def _stored_cal(t: DataType, v: Any) -> Any:
    return _as_type(t, float(v)) if t.is_float else int(v)


def step_and_compare(ffi: Any, lib: Any, code: Any, program: Any, steps: int, seed: int,
                     name: str = "", cal_values: dict | None = None) -> Result:
    """Step the built C of one component and MIL-fixed with the same random inputs; the first
    output or state that differs ends the run (a :class:`Result` with the divergence).
    ``cal_values`` (``{calibration name: stored}``) are written into the C calibration struct
    before stepping and into ``program`` (:func:`apply_calibrations`)."""
    from mbd.pybackend import compile_component_step

    cal_values = cal_values or {}
    ref = compile_component_step(apply_calibrations(program, cal_values))
    c = code.name
    ins, outs, state = ffi.new(f"{c}_in_t *"), ffi.new(f"{c}_out_t *"), ffi.new(f"{c}_state_t *")
    cal = ffi.new(f"{c}_cal_t *", getattr(lib, f"{c}_cal_default"))  # a copy, as an ECU would tune
    cal_types = {prm.name: prm.type for prm in program.params}
    for f in code.calibrations:
        if f.model_name in cal_values:
            setattr(cal, f.name, _stored_cal(cal_types[f.model_name], cal_values[f.model_name]))
    getattr(lib, f"{c}_init")(state)
    step_fns = [getattr(lib, f"{c}_step_{r.suffix}") for r in code.rates]
    plan = _tick_plan(code)
    cols = _input_columns(program, steps, seed)
    in_member = {f.model_name: f.name for f in code.inputs}
    in_fields = [(in_member[n], n, cols[n]) for n, _, _ in program.inputs]
    out_member = {f.model_name: f.name for f in code.outputs}
    out_types = {n: v.type.name for n, v, _ in program.outputs}
    st_fields = [f.name for f in code.states]
    st_labels = [f.model_name or f.name for f in code.states]
    st_types = [f.type_name for f in code.states]
    S = ref.init()
    res = Result(name or c, "ok", blocks=len(program.blocks), seed=seed)
    compared = 0
    got = [getattr(state, f) for f in st_fields]
    if len(got) != len(S) or not all(map(_same, got, S)):
        i = next((j for j, (a, b) in enumerate(zip(got, S)) if not _same(a, b)), min(len(got), len(S)) - 1)
        res.status = "mismatch"
        res.divergence = {"step": -1, "rate": "init", "what": "state", "signal": st_labels[i], "c": got[i],
                          "mil": S[i], "type": st_types[i]}
        return res
    for k in range(steps):
        values = {}
        for member, port, col in in_fields:
            v = col[k]
            setattr(ins, member, v)
            values[port] = v
        for ri, (per, off) in enumerate(plan):
            if k < off or (k - off) % per:
                continue
            step_fns[ri](state, cal, ins, outs)
            want = ref.step(ri, S, values)
            for port, value in want.items():
                gv = getattr(outs, out_member[port])
                if not _same(gv, value):
                    res.status, res.steps, res.compared = "mismatch", k + 1, compared
                    res.divergence = {"step": k, "rate": code.rates[ri].suffix, "what": "output", "signal": port,
                                      "c": _plain(gv), "mil": _plain(value), "type": out_types[port],
                                      "inputs": {p: _plain(values[p]) for p in values}}
                    return res
                compared += 1
            got = [getattr(state, f) for f in st_fields]
            if not all(map(_same, got, S)):
                i = next(j for j, (a, b) in enumerate(zip(got, S)) if not _same(a, b))
                res.status, res.steps, res.compared = "mismatch", k + 1, compared
                res.divergence = {"step": k, "rate": code.rates[ri].suffix, "what": "state", "signal": st_labels[i],
                                  "c": _plain(got[i]), "mil": _plain(S[i]), "type": st_types[i],
                                  "inputs": {p: _plain(values[p]) for p in values}}
                return res
            compared += len(st_fields)
    res.steps, res.compared = steps, compared
    return res


def _plain(v: Any) -> Any:
    """A value for the JSON of a divergence (a non-finite float as its repr)."""
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)
    return v


# ===================================================================== the worker process
@dataclass
class _Item:
    """One component to check: from a spec, or an already built component (``source``)."""

    name: str
    seed: int
    spec: dict | None = None
    source: Any = None

    def build(self) -> Any:
        return build_component(self.spec) if self.spec is not None else self.source


@dataclass
class _Job:
    batch: str
    steps: int
    workdir: str
    profile: str = "host"
    compiler: str = "gcc"
    flags: tuple[str, ...] = UBSAN_FLAGS
    items: list[_Item] = field(default_factory=list)
    #: draw the items in the worker: (seed text, count, max_blocks, first index)
    draw: tuple[str, int, int, int] | None = None
    #: a test hook: (component name, C text) -> C text, applied to every generated .c
    mutate: Callable[[str, str], str] | None = None
    #: also compile every component with :data:`STRICT_FLAGS` (a warning: its build error)
    strict: bool = False
    #: check every component against its model (sil.build's interface check); off only in the
    #: diagnostic runs that look behind a refusal (``INTERFACE_CHECK``)
    interface_check: bool = True


def _draw_items(seed: str, count: int, max_blocks: int, first: int, rejected: Counter) -> list[_Item]:
    r = random.Random(seed)
    items = []
    for i in range(count):
        name = f"d{first + i}"
        spec = random_valid_spec(r, max_blocks, name, rejected)
        items.append(_Item(name, r.getrandbits(62), spec=spec))
    return items


def _worker(conn: Any, job: _Job, log_path: str) -> None:
    """Runs in a forked process: stdout and stderr (UBSan's reports) go to ``log_path``."""
    fd = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    os.environ["UBSAN_OPTIONS"] = "print_stacktrace=1:halt_on_error=1"
    try:
        items = job.items
        if job.draw is not None:
            rejected: Counter = Counter()
            items = _draw_items(*job.draw, rejected=rejected)
            conn.send(("items", [(it.name, it.seed, it.spec) for it in items], dict(rejected)))
        try:
            codes, built, failed = _build(job, items)
        except Exception:
            conn.send(("build_error", traceback.format_exc()))
            return
        from mbd.compiler import component_interface
        for i, item in enumerate(items):
            conn.send(("start", i))
            if item.name in failed:
                res = Result(item.name, "build_error", message=failed[item.name], seed=item.seed,
                             blocks=len(item.spec["blocks"]) if item.spec else 0)
                conn.send(("result", i, dataclasses.asdict(res)))
                continue
            try:
                b = built[item.name]
                program = component_interface(item.build(), "fixed").program
                cal = migrate(item.spec)["cal"] if item.spec is not None else {}
                res = step_and_compare(b.ffi, b.lib, codes[item.name], program, job.steps, item.seed, item.name,
                                       cal_values=cal)
            except Exception:
                res = Result(item.name, "error", message=traceback.format_exc(), seed=item.seed)
            conn.send(("result", i, dataclasses.asdict(res)))
        conn.send(("done",))
    except Exception:
        conn.send(("fatal", traceback.format_exc()))
    finally:
        conn.close()


def _variant(compiler: str, flags: Sequence[str]) -> Any:
    """The sil.build variant of a fuzz build: sil.build's default flags plus ``flags`` (UBSan),
    linked with the sanitizer runtime (:func:`sil.build.variant_with`)."""
    from sil.build import variant_with

    sanitized = any(f.startswith("-fsanitize=") for f in flags)
    return variant_with(f"fuzz-{compiler}-{'ubsan' if sanitized else 'plain'}", flags, compiler=compiler)


def strict_warnings(folder: Path, names: Sequence[str], compiler: str = "clang") -> dict[str, str]:
    """Compile every ``<name>.c`` of ``folder`` with :data:`STRICT_FLAGS` (one compiler run for
    all of them); ``{name: diagnostics}`` of those that do not compile cleanly."""
    import subprocess

    with tempfile.TemporaryDirectory(prefix="mbd-strict-") as tmp:
        files = [str(folder / f"{n}.c") for n in names]
        flags = list(STRICT_FLAGS)
        if "dead_blocks" in AVOID:  # locals left dead by folding cannot be steered around by the draw
            flags += ["-Wno-unused-variable", "-Wno-unused-but-set-variable"]
        r = subprocess.run([compiler, *flags, "-I", str(folder), "-c", *files], capture_output=True,
                           text=True, cwd=tmp)
    if r.returncode == 0:
        return {}
    bad: dict[str, list[str]] = {}
    current = None
    for line in r.stderr.splitlines():
        m = re.match(r"(?:In file included from )?(.*?/)?([^/:]+)\.c:\d+", line)
        if m and m.group(2) in names:
            current = m.group(2)
        elif line.startswith("In function") or line.endswith("In function"):
            pass
        if current is not None:
            bad.setdefault(current, []).append(line.replace(str(folder) + os.sep, ""))
    if not bad:  # not attributable to one file: every component of the run
        return {n: r.stderr[-3000:] for n in names}
    return {n: f"strict ({compiler} {' '.join(STRICT_FLAGS)}):\n" + "\n".join(v)[-3000:] for n, v in bad.items()}


def _build(job: _Job, items: Sequence[_Item]) -> tuple[dict[str, Any], dict[str, Any], dict[str, str]]:
    """Generate one ECU folder holding every item's component (the real packaging, manifest
    included) and build them into one extension with ``sil.build.build_components`` (the
    interface check of every component against its model and its manifest):
    ``(codes, built, failed)`` by component name; ``failed`` holds the components that did not
    get through (a C printer refusal, the interface check, a strict warning), with the reason."""
    from codegen.ecu import ECU, ECUComponent
    from codegen.package import generate_ecu
    from sil.build import build_components, compiler_override

    profile = _fuzz_profile(job.profile)
    failed: dict[str, str] = {}
    ok = []
    for it in items:
        if it.spec is not None:
            try:
                validate(it.spec)
            except Rejected as e:
                failed[it.name] = f"generation ({e.reason}): CodegenError: {e}"
                continue
        ok.append(it)
    codes: dict[str, Any] = {}
    built: dict[str, Any] = {}
    if not ok:
        return codes, built, failed
    ecu = ECU(job.batch, profile, tuple(ECUComponent(it.build) for it in ok))
    gen = generate_ecu(ecu, job.workdir)
    codes = {code.name: code for code in gen.components}
    if job.mutate is not None:
        manifest_path = gen.path / "manifest.json"
        manifest = json.loads(manifest_path.read_text())
        for code in gen.components:
            p = gen.path / f"{code.name}.c"
            p.write_text(job.mutate(code.name, p.read_text()))
            if f"{code.name}.c" in manifest.get("files", {}):  # the hook edits the C as a miscompile would
                manifest["files"][f"{code.name}.c"]["sha256"] = hashlib.sha256(p.read_bytes()).hexdigest()
        manifest_path.write_text(json.dumps(manifest, indent=2))
    names = [it.name for it in ok]
    if job.strict:
        failed.update(strict_warnings(gen.path, names, job.compiler))
    names = [n for n in names if n not in failed]
    refused: dict[str, Any] = {}
    models = {it.name: it.build() for it in ok if it.name in names} if job.interface_check else {}
    with compiler_override(job.compiler):
        built = build_components(gen.path, names, _variant(job.compiler, job.flags), Path(job.workdir) / "cache",
                                 models=models, refused=refused)
    for n, e in refused.items():
        failed[n] = f"interface check (sil.build): {e}"
    return codes, built, failed


@dataclass
class _Running:
    job: _Job
    proc: Any
    conn: Any
    log: str
    items: list[_Item]
    started: int | None = None
    results: dict[int, Result] = field(default_factory=dict)
    last_message: float = field(default_factory=time.monotonic)
    build_error: str | None = None
    fatal: str | None = None


def _context():
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def run_jobs(jobs: Iterable[_Job], processes: int = 2, timeout: float = 900.0,
             on_items: Callable[[_Job, list[_Item], dict], None] | None = None,
             on_result: Callable[[Result], None] | None = None) -> list[Result]:
    """Run jobs on up to ``processes`` worker processes; a worker that dies (a UBSan report ends
    it) is replaced by one that resumes its batch after the component it was running.
    ``on_result`` is called with each result as it is known (for a progress display)."""
    ctx = _context()
    queue = list(jobs)
    queue.reverse()
    running: list[_Running] = []
    results: list[Result] = []

    def found(res: Result) -> None:
        """A result that no worker message announced (a build error, a worker that died)."""
        results.append(res)
        if on_result is not None:
            on_result(res)

    def start(job: _Job) -> None:
        Path(job.workdir).mkdir(parents=True, exist_ok=True)
        log = str(Path(job.workdir) / f"worker-{uuid.uuid4().hex[:6]}.log")
        recv, send = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_worker, args=(send, job, log), daemon=True)
        proc.start()
        send.close()
        running.append(_Running(job, proc, recv, log, list(job.items)))

    def finish(run: _Running) -> None:
        run.proc.join(10)
        if run.proc.is_alive():
            run.proc.kill()
            run.proc.join()
        running.remove(run)
        log = Path(run.log).read_text(errors="replace") if Path(run.log).exists() else ""
        items = run.items
        if run.build_error is not None:
            if len(items) > 1:  # isolate the component(s) that do not build
                for k, it in enumerate(items):
                    queue.append(dataclasses.replace(run.job, batch=f"{run.job.batch}i{k}", items=[it], draw=None,
                                                     workdir=str(Path(run.job.workdir) / f"i{k}")))
            else:
                it = items[0]
                found(Result(it.name, "build_error", message=run.build_error + "\n" + log[-4000:],
                             spec=it.spec, seed=it.seed))
            return
        done = sorted(run.results)
        results.extend(run.results[i] for i in done)
        if items and len(done) == len(items):
            return
        if not items:  # died before it had its items
            found(Result(run.job.batch, "error", message=(run.fatal or "") + log[-4000:]))
            return
        bad = run.started if run.started is not None and run.started not in run.results else \
            (max(done) + 1 if done else 0)
        it = items[bad]
        status = "sanitizer" if "runtime error" in log else ("timeout" if run.fatal == "timeout" else "error")
        report = log[max(0, log.find("runtime error") - 300):] if status == "sanitizer" else log[-4000:]
        found(Result(it.name, status, message=(run.fatal or "") + report[-6000:], spec=it.spec,
                     seed=it.seed, blocks=len(it.spec["blocks"]) if it.spec else 0))
        rest = items[bad + 1:]
        if rest:
            queue.append(dataclasses.replace(run.job, batch=f"{run.job.batch}r{bad + 1}", items=rest, draw=None,
                                             workdir=str(Path(run.job.workdir) / f"r{bad + 1}")))

    while queue or running:
        while queue and len(running) < processes:
            start(queue.pop())
        ready = multiprocessing.connection.wait([r.conn for r in running], timeout=5.0)
        now = time.monotonic()
        for run in list(running):
            if run.conn in ready:
                try:
                    msg = run.conn.recv()
                except (EOFError, OSError):
                    finish(run)
                    continue
                run.last_message = now
                kind = msg[0]
                if kind == "items":
                    run.items = [_Item(n, s, spec=sp) for n, s, sp in msg[1]]
                    if on_items is not None:
                        on_items(run.job, run.items, msg[2])
                elif kind == "start":
                    run.started = msg[1]
                elif kind == "result":
                    d = msg[2]
                    res = Result(**d)
                    res.spec = run.items[msg[1]].spec
                    run.results[msg[1]] = res
                    if on_result is not None:
                        on_result(res)
                elif kind == "build_error":
                    run.build_error = msg[1]
                elif kind == "fatal":
                    run.fatal = msg[1]
            elif now - run.last_message > timeout:
                run.fatal = "timeout"
                run.proc.kill()
                finish(run)
    return results


# ===================================================================== checking components
def _workdir(base: "str | Path | None") -> Path:
    return Path(base) if base is not None else Path(tempfile.mkdtemp(prefix="mbd-fuzz-"))


def check_specs(specs: Sequence[dict], steps: int = 500, seed: "int | Sequence[int]" = 0, *, batch_size: int = 20,
                processes: int = 2, profile: str = "host", compiler: str = "gcc",
                workdir: "str | Path | None" = None, keep: bool = False,
                mutate: Callable[[str, str], str] | None = None, strict: bool = False) -> list[Result]:
    """Check every spec with inputs from ``seed`` (one for all, or one per spec); results in the
    order of ``specs``. Every spec is renamed ``<name>_<i>`` so that one ECU folder can hold them.
    ``strict``: also compile them with :data:`STRICT_FLAGS` (a warning is a build error)."""
    base = _workdir(workdir)
    seeds = [seed] * len(specs) if isinstance(seed, int) else list(seed)
    if len(seeds) != len(specs):
        raise ValueError(f"{len(specs)} specs but {len(seeds)} seeds")
    items = []
    for i, (s, sd) in enumerate(zip(specs, seeds)):
        s = copy.deepcopy(s)
        s["name"] = f"{s['name']}_{i}"
        items.append(_Item(s["name"], sd, spec=s))
    jobs = [_Job(f"chk{j}", steps, str(base / f"chk{j}"), profile, compiler, items=items[j:j + batch_size],
                 mutate=mutate, strict=strict)
            for j in range(0, len(items), batch_size)]
    try:
        results = run_jobs(jobs, processes)
    finally:
        if not keep:
            shutil.rmtree(base, ignore_errors=True)
    by_name = {r.name: r for r in results}
    return [by_name[it.name] for it in items]


def check_spec(spec: dict, steps: int = 500, seed: int = 0, **kw: Any) -> Result:
    return check_specs([spec], steps, seed, **kw)[0]


def check_component(comp: Any, steps: int = 500, rng: Any = 0, *, profile: str = "host", compiler: str = "gcc",
                    workdir: "str | Path | None" = None, keep: bool = False,
                    mutate: Callable[[str, str], str] | None = None) -> Result:
    """Generate the C of ``comp``, build it with UBSan and compare it step by step with MIL-fixed
    over ``steps`` steps of random inputs drawn from ``rng`` (a seed, ``random.Random`` or numpy
    Generator). The stepping runs in a forked worker, so a sanitizer report is a result here."""
    seed = _as_random(rng).getrandbits(62)
    spec = getattr(comp, "fuzz_spec", None)
    base = _workdir(workdir)
    job = _Job("chk", steps, str(base / "chk"), profile, compiler,
               items=[_Item(comp.name, seed, spec=spec, source=comp)], mutate=mutate)
    if spec is not None:
        job.items[0].source = None
    try:
        (res,) = run_jobs([job], 1)
    finally:
        if not keep:
            shutil.rmtree(base, ignore_errors=True)
    return res


# ===================================================================== the campaign
def type_family(t: DataType) -> str:
    if t.is_float:
        return "double" if t.word == 64 else "single"
    if t.is_bool:
        return "boolean"
    if t.frac == 0 and t.word in (8, 16, 32):
        return "integer"
    return "fixed signed" if t.signed else "fixed unsigned"


def block_family(spec: dict, b: dict, types: dict[str, DataType] | None = None) -> str:
    """The type family of a block: ``mixed`` when its inputs and output mix floating and
    fixed-point or integer types, else the family of its output (or, for floats, the family)."""
    types = types if types is not None else spec_types(spec)
    ts = [types[x] for x in b["in"] if x in types] + ([types[b["name"]]] if b["name"] in types else [])
    fam = {type_family(t) for t in ts} - {"boolean"}
    if fam & {"double", "single"} and fam - {"double", "single"}:
        return "mixed"
    if b["name"] in types:
        return type_family(types[b["name"]])
    return "unknown"


def spec_features(spec: dict) -> set[str]:
    """The features of issue 9 section 7 a spec exercises."""
    spec = migrate(spec)
    f: set[str] = set()
    sts = {(spec["period"], 0.0)} | {tuple(b["args"]["sample_time"]) for b in spec["blocks"]
                                     if b["args"].get("sample_time")}
    if len(sts) > 1:
        f.add("multi-rate")
    if any(st[1] for st in sts):
        f.add("offsets")
    if any(b["kind"] == "RateTransition" and b["args"].get("delay") for b in spec["blocks"]):
        f.add("rate transition delay")
    if spec["cal"]:
        f.add("non-default calibrations")
    if any(parse_type(ip["type"]).is_float for ip in spec["inports"]):
        f.add("float inports with extremes")
    types = spec_types(spec)
    if any(block_family(spec, b, types) == "mixed" for b in spec["blocks"]):
        f.add("mixed fixed/float")
    for kind, name in (("Lookup1D", "lookup 1D"), ("Lookup2D", "lookup 2D")):
        if any(b["kind"] == kind for b in spec["blocks"]):
            f.add(name)
    return f


#: (pattern in a failure's message or divergence, the known defect of issue 9 it shows)
_KNOWN = (("manifest has", "4: multi-rate held values refused by the interface check"),
          ("redefinition of", "5: duplicate mbd_lut_1 in accelerated SIL"),
          ("conflicting types for", "5: duplicate mbd_lut_1 in accelerated SIL"),
          ("not yet printed", "6: Lookup2D not printed in C"),
          ("simulation time", "7: time op refused in C"),
          ("read the time", "7: time op refused in C"),
          ("unused-variable", "8: dead blocks leave unused const locals"),
          ("unused-but-set-variable", "8: dead blocks leave unused const locals"),
          ("tautological", "9: one signal on both inputs (tautological compare)"),
          ("whole number of base ticks", "10: sample periods compared as floats"),
          ("not a whole number", "10: sample periods compared as floats"))



def failure_signature(res: "Result") -> str | None:
    """A text of a failure's message that a shrunk variant must keep (the pattern of its known
    defect, else the first error line of a build error), so that shrinking does not wander off to
    another failure with the same status; None for mismatches and sanitizer reports."""
    if res.status not in ("build_error", "error"):
        return None
    for pat, _ in _KNOWN:
        if pat in res.message:
            return pat
    m = re.search(r"error: ([^\n\[]+)", res.message)
    return m.group(1).strip() if m else None


def known_defect(res: "Result") -> str:
    """The known defect of issue 9 a failure most likely shows (by its message), or ``""``. A
    mismatch is told apart by its inputs: a NaN input to a boolean signal (3), floating values in
    a fixed signal's divergence (1 or 2: told apart by shrinking)."""
    text = res.message + json.dumps(res.divergence or {}, default=str)
    for pat, label in _KNOWN:
        if pat in text:
            return label
    d = res.divergence or {}
    if res.status == "mismatch" and d:
        ins = [v for v in (d.get("inputs") or {}).values()]
        if d.get("type") == "boolean" and any(v == "nan" for v in ins):
            return "3: NaN->boolean is 1 in C"
        if any(isinstance(v, float) or v in ("inf", "-inf", "nan") for v in ins) or \
                (res.spec is not None and "mixed fixed/float" in spec_features(res.spec)):
            return "1/2: a mixed fixed/float op or double->fixed conversion"
    return ""


@dataclass
class Summary:
    diagrams: int = 0
    blocks: int = 0
    steps: int = 0
    mismatches: int = 0
    rejected: int = 0
    #: values compared (outputs and states, over all steps)
    compared: int = 0
    sanitizer: int = 0
    errors: int = 0
    build_errors: int = 0
    rejected_by: dict = field(default_factory=dict)
    kinds: dict = field(default_factory=dict)
    #: blocks per type family (:func:`block_family`)
    families: dict = field(default_factory=dict)
    #: diagrams per feature (:func:`spec_features`), closed loops included
    features: dict = field(default_factory=dict)
    #: failures per known defect (:func:`known_defect`; "" is none known)
    defects: dict = field(default_factory=dict)
    #: failures per compiler/variant
    variants: dict = field(default_factory=dict)
    failures: list = field(default_factory=list)
    #: closed loops (accelerated SIL with plant-side lookups): checked, failed
    loops: int = 0
    loops_failed: int = 0
    seconds: float = 0.0

    @property
    def failed(self) -> int:
        return self.mismatches + self.sanitizer + self.errors + self.build_errors + self.loops_failed

    @property
    def passed(self) -> int:
        return self.diagrams + self.loops - self.failed

    def __str__(self) -> str:
        rej = ", ".join(f"{k} {v}" + (" = known defect 10" if k == "generator:SampleTimeError" else "")
                        for k, v in sorted(self.rejected_by.items()) if k != "unprinted")

        def counts(d: dict) -> str:
            return ", ".join(f"{k} {v}" for k, v in sorted(d.items(), key=lambda kv: (-kv[1], kv[0]))) or "none"
        text = (f"differential: {self.diagrams} diagrams, {self.blocks} blocks, {self.steps} steps, "
                f"{self.compared} values compared; {self.loops} closed loops; {self.mismatches} mismatches, "
                f"{self.sanitizer} sanitizer reports, {self.build_errors} build errors, {self.errors} errors, "
                f"{self.loops_failed} failed loops; {self.rejected} draws rejected ({rej or 'none'}), "
                f"{self.rejected_by.get('unprinted', 0)} kept unprinted; {self.seconds:.1f} s")
        text += "\n  blocks per kind: " + counts(self.kinds)
        text += "\n  blocks per type family: " + counts(self.families)
        text += "\n  diagrams per feature: " + counts(self.features)
        if self.failures:
            text += "\n  failures per known defect: " + counts({k or "not a known one": v
                                                               for k, v in self.defects.items()})
            text += "\n  failures per build: " + counts(self.variants)
        for f in self.failures[:12]:
            text += "\n  " + f.describe()[:400].replace("\n", " | ")
        text += f"\n{self.passed} passed, {self.failed} failed"
        return text


def _variants(compilers: Sequence[str]) -> list[tuple[str, bool]]:
    """(compiler, strict) per batch, cycling: UBSan with each compiler, and with ``strict`` every
    other batch per compiler also compiled with :data:`STRICT_FLAGS` and -Werror."""
    out = []
    for c in compilers:
        out.append((c, False))
    if "strict" in FEATURES:
        for c in compilers:
            out.append((c, True))
    return out


def run_campaign(n: int, seed: int = 0, steps: int = 300, *, max_blocks: int = 12, batch_size: int = 20,
                 processes: int = 2, workdir: "str | Path | None" = None, keep: bool = False,
                 profiles: Sequence[str] = ("host", "host", "host_logical_shift"),
                 compilers: Sequence[str] | None = None, loops: int = 0,
                 on_result: Callable[[Any], None] | None = None) -> Summary:
    """``n`` random diagrams from ``seed``, each checked over ``steps`` base ticks; batches of
    ``batch_size`` are drawn, generated as one ECU folder (codegen.package, manifest included),
    built by ``sil.build.build_components`` (interface checks) and run by ``processes`` workers.
    The batches cycle through ``profiles`` (the plain host, and the host without arithmetic right
    shifts) and through the compilers (default: gcc, and clang if it is installed, each with its
    own UBSan), with and without the strict -Werror compile (:func:`_variants`). ``loops``: that
    many closed loops with plant-side lookups (:func:`check_loops`) too. ``on_result`` is called
    with each diagram's and loop's result as it is known (a progress display)."""
    t0 = time.monotonic()
    if compilers is None:
        compilers = ("gcc", "clang") if shutil.which("clang") else ("gcc",)
    variants = _variants(compilers)
    base = _workdir(workdir)
    summary = Summary()
    rejected: Counter = Counter()
    kinds: Counter = Counter()
    families: Counter = Counter()
    features: Counter = Counter()
    job_of: dict[str, str] = {}

    def on_items(job: _Job, items: list[_Item], rej: dict) -> None:
        rejected.update(rej)
        for it in items:
            job_of[it.name] = f"{job.compiler}{' strict' if job.strict else ''}"
            kinds.update(b["kind"] for b in it.spec["blocks"])
            types = spec_types(it.spec)
            families.update(block_family(it.spec, b, types) for b in it.spec["blocks"])
            features.update(spec_features(it.spec))

    jobs = []
    for j, first in enumerate(range(0, n, batch_size)):
        count = min(batch_size, n - first)
        cc, strict = variants[j % len(variants)]
        jobs.append(_Job(f"fz{j}", steps, str(base / f"fz{j}"), profiles[j % len(profiles)],
                         cc, draw=(f"{seed}:{j}", count, max_blocks, first), strict=strict,
                         interface_check=INTERFACE_CHECK))
    try:
        results = run_jobs(jobs, processes, on_items=on_items, on_result=on_result)
        loop_results = check_loops(loops, seed, workdir=base / "loops", on_result=on_result) \
            if loops and "closed_loops" in FEATURES else []
    finally:
        if not keep:
            shutil.rmtree(base, ignore_errors=True)
    for res in results:
        summary.diagrams += 1
        summary.blocks += len(res.spec["blocks"]) if res.spec else res.blocks
        summary.steps += res.steps
        summary.compared += res.compared
        if res.status == "mismatch":
            summary.mismatches += 1
        elif res.status == "sanitizer":
            summary.sanitizer += 1
        elif res.status == "build_error":
            summary.build_errors += 1
        elif not res.ok:
            summary.errors += 1
        if not res.ok:
            summary.failures.append(res)
            summary.defects[known_defect(res)] = summary.defects.get(known_defect(res), 0) + 1
            v = job_of.get(res.name, "?")
            summary.variants[v] = summary.variants.get(v, 0) + 1
    for res in loop_results:
        summary.loops += 1
        features["plant-side lookups"] += 1
        kinds.update(res.kinds)
        if not res.ok:
            summary.loops_failed += 1
            summary.failures.append(res)
            summary.defects[known_defect(res)] = summary.defects.get(known_defect(res), 0) + 1
    summary.rejected = sum(v for k, v in rejected.items() if k != "unprinted")
    summary.rejected_by = dict(rejected)
    summary.kinds = dict(kinds)
    summary.families = dict(families)
    summary.features = dict(features)
    summary.seconds = time.monotonic() - t0
    return summary


# ===================================================================== shrinking
def _signals_used(spec: dict) -> Counter:
    used: Counter = Counter()
    for b in spec["blocks"]:
        used.update(s for s in b["in"] if s)
    used.update(o["src"] for o in spec["outports"])
    return used


def _rename(spec: dict, old: str, new: str) -> None:
    for b in spec["blocks"]:
        b["in"] = [new if s == old else s for s in b["in"]]
    for o in spec["outports"]:
        if o["src"] == old:
            o["src"] = new


def spec_types(spec: dict) -> dict[str, DataType]:
    """The type of every signal of a spec, as the blocks' rules give them (the signals whose type
    cannot be told -- around a loop without a declared type -- are left out)."""
    types = {ip["name"]: parse_type(ip["type"]) for ip in spec["inports"]}
    for _ in range(3):
        for b in spec["blocks"]:
            ins = [types.get(x) for x in b["in"]]
            try:
                types[b["name"]] = infer_out_type(b["kind"], b["args"], ins)
            except (IndexError, ValueError, MbdError):
                pass
    return types


def _without_block(spec: dict, i: int, replacement: str | None) -> dict | None:
    s = migrate(copy.deepcopy(spec))
    blk = s["blocks"].pop(i)
    s["cal"] = {k: v for k, v in s["cal"].items() if not k.startswith(blk["name"] + "/")}
    if replacement is None:
        if _signals_used(s)[blk["name"]]:
            return None
    else:
        _rename(s, blk["name"], replacement)
        t = spec_types(s).get(replacement)
        for o in s["outports"]:  # an outport now read from the replacement takes its type
            if o["src"] == replacement and t is not None:
                o["type"] = t.name
    return s


_SIMPLE_TYPES = ("int16", "sfix16_En8", "int32", "uint8")


def _candidates(spec: dict) -> Iterable[dict]:
    """Smaller or simpler variants of ``spec``, the most reducing first."""
    blocks = spec["blocks"]
    used = _signals_used(spec)
    # 1. dead blocks (nothing reads them), the last first
    for i in range(len(blocks) - 1, -1, -1):
        if not used[blocks[i]["name"]]:
            c = _without_block(spec, i, None)
            if c is not None:
                yield c
    # 2. fewer outports
    if len(spec["outports"]) > 1:
        for j in range(len(spec["outports"])):
            c = copy.deepcopy(spec)
            del c["outports"][j]
            yield c
    # 2b. an outport read from an inport instead (what only it needed dies), or typed as its source
    types = spec_types(spec)
    for j, o in enumerate(spec["outports"]):
        for ip in spec["inports"]:
            if o["src"] != ip["name"]:
                c = copy.deepcopy(spec)
                c["outports"][j].update(src=ip["name"], type=ip["type"])
                yield c
        if o["src"] in types and types[o["src"]].name != o["type"]:
            c = copy.deepcopy(spec)
            c["outports"][j]["type"] = types[o["src"]].name
            yield c
    # 3. a block bypassed: its readers read one of its inputs (or an inport) instead
    for i in range(len(blocks) - 1, -1, -1):
        b = blocks[i]
        seen = set()
        for src in list(b["in"]) + [ip["name"] for ip in spec["inports"]]:
            if src and src != b["name"] and src not in seen:
                seen.add(src)
                c = _without_block(spec, i, src)
                if c is not None:
                    yield c
                    if b["kind"] == "RateTransition":  # its readers move to the component's rate
                        c = copy.deepcopy(c)
                        for blk in c["blocks"]:
                            if src in blk["in"] and blk["kind"] != "RateTransition":
                                blk["args"]["sample_time"] = None
                        yield c
    # 4. unused inports
    if len(spec["inports"]) > 1:
        for j, ip in enumerate(spec["inports"]):
            if not used[ip["name"]]:
                c = copy.deepcopy(spec)
                del c["inports"][j]
                yield c
    # 5. simpler parameters: default modes, inherited types, fewer points, shorter delays
    for i, b in enumerate(blocks):
        for key, value in _SIMPLIFY.items():
            if key in b["args"] and b["args"][key] is not None and b["args"][key] != value:
                if key in ("dtype",) and b["kind"] == "DataTypeConversion":
                    continue
                c = copy.deepcopy(spec)
                c["blocks"][i]["args"][key] = value
                if key in ("lower", "upper") and b["kind"] == "DiscretePID":
                    c["blocks"][i]["args"]["lower"] = c["blocks"][i]["args"]["upper"] = None
                yield c
        a = b["args"]
        if b["kind"] == "Delay" and a.get("n", 1) > 1:
            c = copy.deepcopy(spec)
            c["blocks"][i]["args"]["n"] = 1
            yield c
        if b["kind"] == "Lookup2D":
            for axis, key in ((0, "bpx"), (1, "bpy")):
                if len(a[key]) > 2:
                    for j in range(len(a[key])):
                        c = copy.deepcopy(spec)
                        ca = c["blocks"][i]["args"]
                        del ca[key][j]
                        if axis == 0:
                            del ca["table"][j]
                        else:
                            for row in ca["table"]:
                                del row[j]
                        yield c
        if a.get("sample_time") and a["sample_time"][1]:  # an offset: gone from every block of that rate
            c = copy.deepcopy(spec)
            for blk in c["blocks"]:
                if blk["args"].get("sample_time") == a["sample_time"]:
                    blk["args"]["sample_time"] = [a["sample_time"][0], 0.0]
            yield c
        if b["kind"] == "Lookup1D" and len(a["breakpoints"]) > 2:
            for j in range(len(a["breakpoints"])):
                c = copy.deepcopy(spec)
                del c["blocks"][i]["args"]["breakpoints"][j]
                del c["blocks"][i]["args"]["table"][j]
                yield c
        for key in ("initial", "k", "gain", "threshold", "constant", "value"):
            if a.get(key) not in (None, 0.0, 1.0):
                for v in (0.0, 1.0):
                    c = copy.deepcopy(spec)
                    c["blocks"][i]["args"][key] = v
                    yield c
        if "sample_time" in a and a["sample_time"] is not None and b["kind"] != "RateTransition" and \
                list(a["sample_time"]) == [spec["period"], 0.0]:
            c = copy.deepcopy(spec)
            c["blocks"][i]["args"]["sample_time"] = None
            yield c
    # 5b. default calibrations, one at a time
    for key in migrate(spec)["cal"]:
        c = migrate(copy.deepcopy(spec))
        del c["cal"][key]
        yield c
    # 6. simpler interface types
    for j, ip in enumerate(spec["inports"]):
        for t in _SIMPLE_TYPES:
            if ip["type"] != t:
                c = copy.deepcopy(spec)
                c["inports"][j]["type"] = t
                yield c


_SIMPLIFY = {"rnd": "floor", "ovf": "saturate", "dtype": None, "acc_type": None, "param_type": None,
             "state_type": None, "coef_type": None, "bp_type": None, "table_type": None, "tunable": None,
             "lower": None, "upper": None, "delay": None, "anti_windup": None, "kb": None, "bpx_type": None,
             "bpy_type": None}


def _cost(spec: dict) -> tuple:
    """How big a spec is, lexicographically: blocks, blocks the outports read, outports, inports
    (read, then all), outports not typed as their source, then parameters that are not at their
    simplest, then lookup points and delay lengths, then interface types."""
    blocks = spec["blocks"]
    args = sum(1 for b in blocks for k, v in b["args"].items()
               if k in _SIMPLIFY and v is not None and v != _SIMPLIFY[k]
               and not (k == "dtype" and b["kind"] == "DataTypeConversion"))
    values = sum(1 for b in blocks for k in ("initial", "k", "gain", "threshold", "constant", "value")
                 if b["args"].get(k) not in (None, 0.0, 1.0))
    values += sum(1 for b in blocks if b["args"].get("sample_time") is not None and b["kind"] != "RateTransition"
                  and list(b["args"]["sample_time"]) == [spec["period"], 0.0])
    sizes = sum(len(b["args"].get("breakpoints", ())) + b["args"].get("n", 0) if b["kind"] in ("Lookup1D", "Delay")
                else 0 for b in blocks)
    sizes += sum(len(b["args"]["bpx"]) + len(b["args"]["bpy"]) for b in blocks if b["kind"] == "Lookup2D")
    sizes += sum(1 for b in blocks if b["args"].get("sample_time") and b["args"]["sample_time"][1])
    values += len(spec.get("cal") or {})
    rank = sum(_SIMPLE_TYPES.index(ip["type"]) if ip["type"] in _SIMPLE_TYPES else len(_SIMPLE_TYPES)
               for ip in spec["inports"])
    types = spec_types(spec)
    retyped = sum(1 for o in spec["outports"] if o["src"] in types and types[o["src"]].name != o["type"])
    used = _signals_used(spec)
    inports_used = sum(1 for ip in spec["inports"] if used[ip["name"]])
    return (len(blocks), len(_live(spec)), len(spec["outports"]), inports_used, len(spec["inports"]), retyped,
            args, values, sizes, rank)


def _live(spec: dict) -> set[str]:
    """The blocks the outports read, directly or not."""
    ins = {b["name"]: b["in"] for b in spec["blocks"]}
    live: set[str] = set()
    todo = [o["src"] for o in spec["outports"]]
    while todo:
        n = todo.pop()
        if n in ins and n not in live:
            live.add(n)
            todo.extend(x for x in ins[n] if x)
    return live


def shrink(spec: dict, failing_predicate: Callable[[dict], bool], *, max_evaluations: int = 3000,
           chunk: int = 16, log: Callable[[str], None] | None = None) -> dict:
    """A minimal variant of ``spec`` for which ``failing_predicate`` still holds (greedy: the first
    candidate of :func:`_candidates` that still fails is taken, until none does).

    ``failing_predicate(spec) -> bool`` must be True for ``spec``. If it has a ``many`` attribute
    (``many(specs) -> list[bool]``), candidates are evaluated ``chunk`` at a time through it -- for
    the C checks that means one build for a whole chunk."""
    many = getattr(failing_predicate, "many", None) or (lambda specs: [failing_predicate(s) for s in specs])
    current = copy.deepcopy(spec)
    evaluations = 0
    progress = True
    while progress and evaluations < max_evaluations:
        progress = False
        pending: list[dict] = []
        cost = _cost(current)
        gen = (c for c in _candidates(current) if _cost(c) < cost)
        while evaluations < max_evaluations:
            pending = [c for _, c in zip(range(chunk), gen)]
            if not pending:
                break
            verdicts = many(pending)
            evaluations += len(pending)
            hit = next((c for c, v in zip(pending, verdicts) if v), None)
            if hit is not None:
                current = hit
                progress = True
                if log:
                    log(f"shrink: {len(current['blocks'])} blocks, {len(current['outports'])} outports "
                        f"({evaluations} evaluations)")
                break
    return current


class FailurePredicate:
    """``spec -> still fails`` for :func:`shrink`: a candidate fails when its check has the same
    status as the original failure (``mismatch``, ``sanitizer``, ``error``...) with inputs from the
    same seed; a candidate the toolchain refuses does not fail. For a failure in the toolchain
    itself (``status="crash"``) the candidate fails when validating it raises the same exception."""

    def __init__(self, status: str, steps: int, seed: int, exception: str | None = None, processes: int = 2,
                 profile: str = "host", compiler: str = "gcc", strict: bool = False, message: str | None = None):
        self.status, self.steps, self.seed, self.exception = status, steps, seed, exception
        self.processes, self.profile, self.compiler, self.strict = processes, profile, compiler, strict
        #: a text the failure's message must contain too (a build error's reason), so that a
        #: shrunk spec fails the same way
        self.message = message

    def __call__(self, spec: dict) -> bool:
        return self.many([spec])[0]

    def many(self, specs: Sequence[dict]) -> list[bool]:
        verdicts: list[bool | None] = []
        valid = []
        for s in specs:
            try:
                validate(s)
            except Rejected as e:
                if e.reason == "unprinted" and self.status == "build_error":
                    verdicts.append(None)
                    valid.append(s)
                else:
                    verdicts.append(False)
                continue
            except Exception as e:  # a toolchain crash while compiling or printing
                verdicts.append(self.status == "crash" and type(e).__name__ == self.exception)
                continue
            except BaseException:
                raise
            if self.status == "crash":
                verdicts.append(False)
                continue
            verdicts.append(None)
            valid.append(s)
        if valid:
            results = iter(check_specs(valid, self.steps, self.seed, processes=self.processes, profile=self.profile,
                                       compiler=self.compiler, strict=self.strict))

            def same(res: Result) -> bool:
                return res.status == self.status and (self.message is None or self.message in res.message)
            verdicts = [same(next(results)) if v is None else v for v in verdicts]
        return [bool(v) for v in verdicts]


# ===================================================================== regressions
def save_regression(spec: dict, result: Result, reason: str, *, xfail: bool = True, steps: int | None = None,
                    folder: "str | Path" = REGRESSIONS, name: str | None = None, compiler: str = "gcc",
                    strict: bool = False) -> Path:
    """Keep a (shrunk) failing spec as a JSON regression that the tests replay every run (with
    ``compiler``, and the strict -Werror compile if ``strict``)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    name = name or f"{result.status}_{spec['name']}"
    path = folder / f"{name}.json"
    data = {"name": name, "reason": reason, "xfail": xfail, "status": result.status,
            "steps": steps or max(result.steps, 1), "seed": result.seed, "divergence": result.divergence,
            "message": result.message[-3000:] if result.message else "", "spec": migrate(spec),
            "compiler": compiler, "strict": strict}
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    return path


def save_loop_regression(res: "LoopResult", reason: str, *, xfail: bool = True, folder: "str | Path" = REGRESSIONS,
                         name: str | None = None) -> Path:
    """Keep a failing closed loop (its :func:`loop_recipe`) as a JSON regression."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    name = name or f"loop_{res.status}_{res.name}"
    path = folder / f"{name}.json"
    data = {"name": name, "reason": reason, "xfail": xfail, "status": res.status, "divergence": res.divergence,
            "message": res.message[-3000:], "loop": res.recipe}
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    return path


def load_regressions(folder: "str | Path" = REGRESSIONS) -> list[dict]:
    """Every regression of ``folder``, its spec migrated to :data:`SPEC_VERSION` (:func:`migrate`)
    and its build settings defaulted (gcc, not strict: what older regressions were built with)."""
    out = []
    for p in sorted(Path(folder).glob("*.json")):
        reg = json.loads(p.read_text())
        if "loop" in reg:  # a closed loop (save_loop_regression): its recipe, no spec
            reg.setdefault("steps", 0)
            reg.setdefault("seed", 0)
            out.append(reg)
            continue
        reg["spec"] = migrate(reg["spec"])
        reg.setdefault("compiler", "gcc")
        reg.setdefault("strict", False)
        out.append(reg)
    return out


def replay_regressions(regs: Sequence[dict], processes: int = 2) -> dict[str, Result]:
    """Check every regression (one build per compiler and strictness): ``{name: Result}``."""
    out: dict[str, Result] = {}
    groups: dict[tuple, list[dict]] = {}
    for reg in regs:
        if "loop" in reg:
            with tempfile.TemporaryDirectory(prefix="mbd-loop-") as tmp:
                out[reg["name"]] = check_loop(reg["loop"], tmp)
            continue
        groups.setdefault((reg["compiler"], reg["strict"]), []).append(reg)
    for (cc, strict), group in groups.items():
        if cc == "clang" and not shutil.which("clang"):
            cc = "gcc"
        steps = max(r["steps"] for r in group)
        results = check_specs([r["spec"] for r in group], steps, [r["seed"] for r in group], compiler=cc,
                              strict=strict, processes=processes)
        out.update({r["name"]: res for r, res in zip(group, results)})
    return out


__all__ = ["random_spec", "random_valid_spec", "random_component", "build_component", "validate", "Rejected",
           "check_component", "check_spec", "check_specs", "step_and_compare", "Result", "Summary",
           "run_campaign", "shrink", "FailurePredicate", "save_regression", "load_regressions",
           "replay_regressions", "migrate", "failure_signature", "spec_features", "block_family", "type_family", "known_defect",
           "check_loop", "check_loops", "loop_recipe", "loop_model", "LoopResult", "AVOID", "KNOWN_DEFECTS",
           "FEATURES", "strict_warnings", "apply_calibrations", "draw_calibrations"]


# ===================================================================== closed loops with plant-side lookups
@dataclass
class LoopResult(Result):
    """The check of one closed loop (accelerated SIL against MIL-fixed)."""

    kinds: dict = field(default_factory=dict)
    recipe: dict = field(default_factory=dict)


def loop_recipe(r: random.Random, name: str) -> dict:
    """A small closed loop as plain data: a plant-side lookup (PiecewiseLinear on time, or a
    double Lookup1D on the plant's integrator state, or both), an optional Step, and a component
    with a Lookup1D inside (none with ``loop_two_lookups`` in :data:`AVOID`) of a fixed or float
    type; the component's output drives the integrator."""
    period = r.choice((0.01, 0.02, 0.05))
    fixed_types = ("sfix16_En8", "sfix16_En10", "int16", "ufix12_En4", "sfix32_En16")
    in_type = r.choice(fixed_types + ("double", "single"))
    out_type = r.choice(fixed_types + ("double",))
    plant = r.choice(("pwl", "lookup", "both"))
    times = sorted({round(r.uniform(0.0, 2.0), 3) for _ in range(r.randint(2, 5))} | {0.0})
    if len(times) < 2:
        times = [0.0, 1.0]
    pwl = [float(f"{r.uniform(-4, 4):.4g}") for _ in times]
    bps = sorted({float(f"{r.uniform(-5, 5):.3g}") for _ in range(r.randint(2, 5))} | {-6.0, 6.0})
    plant_table = [float(f"{r.uniform(-3, 3):.4g}") for _ in bps]
    t_in = parse_type(in_type)
    cbps = sorted({_float_value(r, t_in, extremes=False) if t_in.is_float else _real_in(r, t_in)
                   for _ in range(r.randint(2, 5))} | {-2.0 if t_in.signed else 0.0, 4.0})
    inside = "lookup" if "loop_two_lookups" not in AVOID else "gain"
    dt = period / r.choice((1, 2, 5))
    return {"name": name, "period": period, "in_type": in_type, "out_type": out_type, "plant": plant,
            "times": times, "pwl": pwl, "bps": bps, "plant_table": plant_table, "inside": inside,
            "cbps": cbps, "ctable": [float(f"{r.uniform(-1, 1):.3g}") for _ in cbps],
            "rnd": r.choice(ROUNDINGS), "step": r.random() < 0.5, "dt": dt,
            # a component that reads the simulation time is refused by design (docs/codegen.md,
            # "What is refused"): the loops' components get their time through an inport
            "time_inside": False,
            "t_step": round(r.randint(1, 50) * dt + (0.0 if "step_on_tick" not in AVOID else dt / 3), 9),
            "t_end": 3.0}


def loop_model(rec: dict) -> tuple[Any, Callable[[], Any]]:
    """``(diagram, component factory)`` of a :func:`loop_recipe`."""
    from mbd.diagram import Component, Diagram

    def ctrl() -> Any:
        c = Component(f"{rec['name']}_ctrl", rec["period"])
        a = c.inport("a", rec["in_type"])
        bb = c.inport("b", "double")
        y = c.outport("u", rec["out_type"])
        if rec["inside"] == "lookup":
            lut = c.add(B.Lookup1D(rec["cbps"], rec["ctable"], rnd=rec["rnd"],
                                   dtype=rec["out_type"]), "lut")
        else:
            lut = c.add(B.Gain(0.5, dtype=rec["out_type"], rnd=rec["rnd"]), "lut")
        conv = c.add(B.DataTypeConversion(rec["out_type"], rnd=rec["rnd"]), "conv")
        timed = rec.get("time_inside", False)
        s = c.add(B.Sum("+-+" if timed else "+-", dtype=rec["out_type"], rnd=rec["rnd"], ovf="saturate"), "sum")
        c.connect(a, lut)
        c.connect(bb, conv)
        c.connect(lut, s.inp.u1)
        c.connect(conv, s.inp.u2)
        if timed:  # a time source inside the component (its C reads the time)
            c.connect(c.add(B.Step(round(7 * rec["period"], 9), 0.0, 1.0, dtype=rec["out_type"]), "kick_in"), s.inp.u3)
        c.connect(s, y)
        return c

    d = Diagram(rec["name"])
    comp = d.add(ctrl(), "ctrl")
    integ = d.add(B.Integrator(), "x")
    if rec["step"]:  # a plant-side Step into the integrator's derivative
        step = d.add(B.Step(rec["t_step"], 0.0, 1.0), "kick")
        add = d.add(B.Sum("++"), "plus")
        d.connect(comp.out.u, add.inp.u1, name="u")
        d.connect(step, add.inp.u2)
        d.connect(add, integ)
    else:
        d.connect(comp.out.u, integ, name="u")
    src_b = d.add(B.PiecewiseLinear(rec["times"], rec["pwl"]), "profile") if rec["plant"] in ("pwl", "both") \
        else d.add(B.Constant(0.25), "profile")
    d.connect(src_b, comp.inp.b, name="b")
    if rec["plant"] in ("lookup", "both"):
        plut = d.add(B.Lookup1D(rec["bps"], rec["plant_table"]), "sensor")
        d.connect(integ, plut)
        d.connect(plut, comp.inp.a, name="a")
    else:
        d.connect(integ, comp.inp.a, name="a")
    d.log("u", "b", "a")
    return d, ctrl


def check_loop(rec: dict, workdir: "str | Path") -> LoopResult:
    """Accelerated SIL (the plant printed by the double backend, the component's generated C,
    one unit built by sil.build) against MIL-fixed, every logged signal bit for bit (NaN equal
    to NaN, by :func:`_same`)."""
    import numpy as np

    from codegen.package import generate_ecu
    from mbd.simulate import Simulator, result_from_logs
    from codegen.ecu import ECU, ECUComponent
    from sil.harness import Placement, _accelerated_unit

    workdir = Path(workdir)
    kinds = Counter(["PiecewiseLinear"] * (rec["plant"] in ("pwl", "both")) + ["Lookup1D"] *
                    ((rec["plant"] in ("lookup", "both")) + (rec["inside"] == "lookup")))
    res = LoopResult(rec["name"], "ok", kinds=dict(kinds), recipe=rec)
    try:
        model, ctrl = loop_model(rec)
        try:
            ref = Simulator(model, mode="fixed", dt=rec["dt"]).run(rec["t_end"])
        except MbdError as e:
            res.status, res.message = "rejected", f"{type(e).__name__}: {e}"
            return res
        try:
            gen = generate_ecu(ECU(f"{rec['name']}_ecu", _fuzz_profile(), (ECUComponent(ctrl),)), workdir)
            probe = Simulator(model, mode="fixed", dt=rec["dt"])
            comp_path = next(iter(model.components().values())).path
            unit = _accelerated_unit(model, probe, {comp_path: Placement(gen.path, f"{rec['name']}_ctrl")},
                                     "default", workdir / "cache")
        except Exception as e:
            res.status, res.message = "build_error", f"{type(e).__name__}: {e}"
            return res
        p = probe.program
        n = probe.n_ticks(rec["t_end"])
        ffi = unit.ffi
        log = ffi.new("double[]", len(p.signals) * (n + 1))
        final = ffi.new("double[]", max(1, len(p.states)))
        unit.run(n, log, final)
        logs = np.frombuffer(ffi.buffer(log), dtype=np.float64).reshape(len(p.signals), n + 1)
        stored = [row if sig.var.type.is_float else row.astype(np.int64) for sig, row in zip(p.signals, logs)]
        got = result_from_logs(p, n, stored, [0.0] * len(p.states), "sil-accelerated", model.name)
        res.steps = n
        for name in ref.names:
            a, b = ref.stored[name], got.stored[name]
            for k in range(len(a)):
                if not _same(b[k].item(), a[k].item()):
                    res.status = "mismatch"
                    res.divergence = {"step": k, "rate": "loop", "what": "signal", "signal": name,
                                      "c": _plain(b[k].item()), "mil": _plain(a[k].item()),
                                      "type": ref.types[name].name if ref.types.get(name) else ""}
                    return res
                res.compared += 1
    except Exception:
        res.status, res.message = "error", traceback.format_exc()
    return res


def check_loops(n: int, seed: int = 0, workdir: "str | Path | None" = None,
                on_result: Callable[[LoopResult], None] | None = None) -> list[LoopResult]:
    """``n`` closed loops from ``seed`` (:func:`loop_recipe`), checked in this process: recipes
    are drawn until ``n`` are representable (a rejected recipe, e.g. a breakpoint its type cannot
    hold, is drawn again, at most ``20 n`` draws)."""
    base = _workdir(workdir)
    r = random.Random(f"{seed}:loops")
    out: list[LoopResult] = []
    for i in range(20 * n):
        if len(out) == n:
            break
        rec = loop_recipe(r, f"loop{i}")
        res = check_loop(rec, base / rec["name"])
        if res.status != "rejected":
            out.append(res)
            if on_result is not None:
                on_result(res)
    return out
