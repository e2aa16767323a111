"""Randomized differential testing of the whole toolchain (issue 4, section 5).

The Csmith / SLforge idea applied to our own generator: random *valid* controller diagrams go
through the whole pipeline -- block lowering, the step IR, the Python backend (MIL-fixed), the C
printer, the packaging, the runtime header, gcc or clang with UBSan -- and the compiled C must
agree bit for bit with MIL-fixed on every output and every state, at every step, with no sanitizer
report.

* :func:`random_spec` draws a diagram as a **spec**: plain JSON data (inports, blocks with their
  parameters and wiring, outports), so that a failing diagram can be saved, replayed and shrunk.
  :func:`build_component` turns a spec into a :class:`~mbd.diagram.Component`;
  :func:`random_component` draws specs until one is valid (a :class:`~mbd.errors.CodegenError` for
  an intermediate wider than 64 bits or a :class:`~mbd.errors.ParameterError` for an
  unrepresentable parameter rejects a draw; the rejections are counted).
* :func:`check_component` / :func:`check_specs` generate the C of one or many components, build
  them (many components in **one** translation unit, one cffi module, to pay the compiler's
  start-up once per batch) with ``-fsanitize=undefined -fno-sanitize-recover=undefined
  -fno-wrapv``, and step C and MIL-fixed side by side with random inputs (uniform stored values,
  5% extremes, 10% rounding ties, 5% small values). A UBSan report ends the process that runs the
  code, so the stepping runs in a forked worker whose stderr goes to a file: the parent sees which
  component it was running, reads the report, and resumes the batch after it. Generated C that
  does not compile is a ``build_error`` of its component (its batch is rebuilt one by one).
* :func:`shrink` reduces a failing spec (removing blocks, outports and inports, rewiring,
  simplifying types and modes) to a small one that still fails; :func:`save_regression` keeps it
  under ``tests/sil/regressions/``, which ``tests/sil/test_differential.py`` replays every run.
* :func:`run_campaign` runs ``n`` diagrams from one seed on ``jobs`` worker processes and returns a
  :class:`Summary` (diagrams, blocks, steps, mismatches, rejected).

Feedback is drawn only through ``UnitDelay``, ``Delay`` and forward-Euler ``DiscreteIntegrator``
blocks (none of which feeds its input through), so a drawn diagram never has an algebraic loop.
Every other block input is wired to an *earlier* signal of the same rate; ``RateTransition``
blocks move signals to a slower rate and back. Block names are ``b<n>``, and now and then a name
the C printer must sanitize or keep apart from its own identifiers. The generator steers around
the patterns of known open bugs (:data:`AVOID`), each kept in view by a strict-xfail regression.
"""
from __future__ import annotations

import copy
import dataclasses
import importlib.util
import json
import math
import multiprocessing
import multiprocessing.connection
import os
import random
import re
import shutil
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
from mbd.types import BOOLEAN, DataType, fixdt, parse_type

SPEC_VERSION = 1
ROUNDINGS = ("floor", "ceiling", "zero", "nearest", "round", "convergent")
OVERFLOWS = ("saturate", "wrap")
#: component periods (whole milliseconds, so every rate is a whole number of ECU base ticks)
PERIODS = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1)
#: the flags of every fuzz build (on top of the C99 and host-build flags)
UBSAN_FLAGS = ("-fsanitize=undefined", "-fno-sanitize-recover=undefined")
BUILD_FLAGS = ("-std=c99", "-O2", "-fno-wrapv", "-UNDEBUG", "-DMBD_HOST_BUILD")
REGRESSIONS = Path(__file__).resolve().parents[1] / "tests" / "sil" / "regressions"

#: Patterns of known, open toolchain bugs that the generator steers around, so that a campaign can
#: find other ones; each has a strict-xfail replay in tests/sil/regressions/ that keeps it in view
#: (when the bug is fixed the replay passes, the xfail fails, and the entry here goes). The checks
#: stay in the generator, should a pattern be listed again:
#:
#: * ``commit_reads_state``: a state write copying another state read its new value (Delay(n >= 2),
#:   delay chains; regressions/mismatch_*.json). Steered around by ``Delay(n=1)`` and a same-type
#:   DataTypeConversion between delays (:meth:`_Draw.into_state`). Fixed in 32ff4ca.
#: * ``state_copied_twice``: after that fix a state copied by two writes got two snapshot locals
#:   (regressions/build_error_state_copied_by_two_commits.json). Steered around by letting at most
#:   one delay store another's state directly. Fixed in 6fa13e2.
#: * ``snapshot_name_clash``: a snapshot's name could clash with a block's local
#:   (regressions/build_error_snapshot_name_clash.json). Steered around by drawing no block names
#:   that start with ``old_``. Fixed in 6fa13e2.
#:
#: None is open.
AVOID: set[str] = set()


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
def _rand_type(r: random.Random, allow_bool: bool = False, max_word: int = 32) -> DataType:
    """A random fixed-point type: sfix/ufix of 4..32 bits, fraction lengths from negative to
    beyond the word; sometimes a standard integer, sometimes (if allowed) boolean."""
    x = r.random()
    if allow_bool and x < 0.05:
        return BOOLEAN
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
    if r.random() < 0.7:
        return _real_in(r, t)
    v = r.uniform(t.min_real, t.max_real)
    return float(f"{v:.6g}") if t.min_real <= float(f"{v:.6g}") <= t.max_real else v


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


# ===================================================================== type inference (the rules of the blocks)
_FIRST_INPUT_KINDS = {"Gain", "Sum", "Product", "Divide", "Abs", "Sign", "MinMax", "Saturation", "DeadZone",
                      "Switch", "RateLimiter", "Relay", "Quantizer", "UnitDelay", "Delay", "DiscreteIntegrator",
                      "ZeroOrderHold", "RateTransition", "DiscretePID"}


def infer_out_type(kind: str, args: dict, in_types: Sequence[DataType]) -> DataType:
    """The output type a block of ``kind`` gets (docs/blocks.md: declared, else inherited)."""
    if kind in ("RelationalOperator", "LogicalOperator", "CompareToConstant"):
        return BOOLEAN
    dtype = args.get("dtype")
    if dtype is not None:
        return parse_type(dtype)
    if kind == "DataTypeConversion":
        raise ValueError("DataTypeConversion needs a dtype")
    if kind == "Lookup1D":
        return parse_type(args["table_type"]) if args.get("table_type") else in_types[0]
    if kind in ("DiscreteTransferFunction", "DiscreteStateSpace", "Constant"):
        return parse_type("double")
    return in_types[0]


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
                           "blocks": [], "outports": []}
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

    def sample_time(self, rate: int) -> list | None:
        if rate == 0:
            return None if self.r.random() < 0.8 else [self.rates[0]["period"], 0.0]
        rt = self.rates[rate]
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
    if r.random() < 0.15:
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
    ins = [g.pick(rate).name for _ in range(n)]
    args = {"kind": r.choice(("min", "max")), "n": n, "dtype": g.maybe_type(0.4)}
    g.add("MinMax", _common(g, rate, args), ins, rate)
    return True


def _limits(r: random.Random, t: DataType, strict: bool = False) -> tuple[float, float]:
    a, b = sorted((_real_near(r, t), _real_near(r, t)))
    if strict and not a < b:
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
    g.add("RelationalOperator", args, [g.pick(rate).name, g.pick(rate).name], rate)
    return True


def _g_logical(g: _Draw, rate: int) -> bool:
    r = g.r
    op = r.choice(("AND", "OR", "NAND", "NOR", "XOR", "NOT"))
    n = 1 if op == "NOT" else r.choice((2, 2, 3))
    args = {"op": op, "n": n}
    st = g.sample_time(rate)
    if st is not None:
        args["sample_time"] = st
    g.add("LogicalOperator", args, [g.pick(rate).name for _ in range(n)], rate)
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


def _g_lookup(g: _Draw, rate: int) -> bool:
    r = g.r
    u = g.pick(rate)
    n = r.randint(2, 6)
    bp_type = None if (r.random() < 0.6 and not u.type.is_bool) else _rand_numeric_type(r)
    bpt = bp_type or u.type
    span = bpt.max_stored - bpt.min_stored + 1
    n = min(n, span)
    stored = sorted(r.sample(range(bpt.min_stored, bpt.max_stored + 1), n)) if span < 10 ** 6 else \
        sorted({r.randint(bpt.min_stored, bpt.max_stored) for _ in range(n)})
    if len(stored) < 2:
        return False
    bps = [q * 2.0 ** -bpt.frac for q in stored]
    table_type = None if r.random() < 0.5 else _rand_numeric_type(r)
    dtype = None if r.random() < 0.4 else _rand_numeric_type(r)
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
        q = r.randint(math.ceil(a * 2.0 ** t.frac), math.floor(b * 2.0 ** t.frac)) if a <= b else 0
        args["initial"] = q * 2.0 ** -t.frac
    else:
        args["initial"] = _real_in(r, t)
    if r.random() < 0.2:
        pt = _rand_type(r)
        args["param_type"] = pt.name
    if r.random() < 0.15:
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
    q = u.type.eps * r.choice((1, 2, 3, 0.75, 1.5, 4, 16, 256, 1000.0))
    args = {"interval": q, "dtype": g.maybe_type(0.5)}
    if r.random() < 0.2:
        args["param_type"] = fixdt(False, r.choice((8, 16, 32)), r.randint(-4, 40)).name
    g.add("Quantizer", _common(g, rate, args), [u.name], rate)
    return True


def _g_constant(g: _Draw, rate: int) -> bool:
    r = g.r
    t = _rand_type(r, allow_bool=True)
    args: dict[str, Any] = {"value": _real_near(r, t), "dtype": t.name}
    if r.random() < 0.2:
        args["tunable"] = True
    if rate:
        args["sample_time"] = [g.rates[rate]["period"], g.rates[rate]["offset"]]
    g.add("Constant", args, [], rate)
    return True


def _g_rate_transition(g: _Draw, rate: int) -> bool:
    """Fast to a slower rate (sample and hold), or a slow rate back to the component's."""
    r = g.r
    slow = [i for i in range(1, len(g.rates)) if g.of_rate(i)]
    if slow and (r.random() < 0.5 or len(g.rates) >= 3):
        src_rate = r.choice(slow)
        u = g.pick(src_rate)
        args: dict[str, Any] = {"sample_time": None if r.random() < 0.5 else [g.rates[0]["period"], 0.0]}
        if g.rates[src_rate]["offset"] == 0 and r.random() < 0.4:
            args["delay"] = True
            args["initial"] = _real_in(r, u.type)
        g.add("RateTransition", args, [u.name], 0)
        return True
    # to a slower rate: a new one, or one there is
    if len(g.rates) < 3 and (len(g.rates) == 1 or r.random() < 0.5):
        m = r.randint(2, 5)
        p0 = g.rates[0]["period"]
        offset = 0.0 if r.random() < 0.75 else r.randint(1, m - 1) * p0
        g.rates.append({"period": round(p0 * m, 9), "offset": round(offset, 9)})
        target = len(g.rates) - 1
    else:
        target = r.randint(1, len(g.rates) - 1)
    u = g.pick(0)
    g.add("RateTransition", {"sample_time": [g.rates[target]["period"], g.rates[target]["offset"]]}, [u.name],
          target)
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
    "Constant": (_g_constant, 1.5), "RateTransition": (_g_rate_transition, 4.5),
}


def random_spec(rng: "random.Random | Any", max_blocks: int = 12, name: str = "fuzz") -> dict:
    """One random diagram as a spec (not yet validated: see :func:`random_component`)."""
    r = _as_random(rng)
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
        rate = 0
        slow = [i for i in range(1, len(g.rates)) if g.of_rate(i)]
        if slow and kind != "RateTransition" and r.random() < 0.4:
            rate = r.choice(slow)
        GENERATORS[kind][0](g, rate)
    # slow signals nobody reads go back to the component's rate, so that the outports see them
    for i in range(1, len(g.rates)):
        unread = [s for s in g.of_rate(i) if s.name not in g.consumed]
        if unread and r.random() < 0.8:
            u = unread[-1]
            g.consumed.add(u.name)
            g.add("RateTransition", {"sample_time": None}, [u.name], 0)
    # feedback: the input of a delay from any signal of its rate, earlier or later (or itself)
    for blk in g.pending_feedback:
        rate = next(s.rate for s in g.signals if s.name == blk["name"])
        src = r.choice(g.of_rate(rate))
        g.consumed.add(src.name)
        if blk["kind"] != "DiscreteIntegrator":
            src = g.into_state(src, parse_type(blk["args"]["dtype"]), rate)
        blk["in"] = [src.name]
    # 1-3 typed outports, reading unread signals first
    fast = [s for s in g.of_rate(0)]
    unread = [s for s in fast if s.name not in g.consumed and not s.name.startswith("in")]
    for j in range(r.randint(1, 3)):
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
    raise ValueError(f"unknown fuzz profile {name!r}")


class Rejected(Exception):
    """A drawn diagram the toolchain rightly refuses (``reason``: ``codegen`` or ``parameter``)."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


def validate(spec: dict) -> tuple[Any, Any]:
    """``(component, program)`` of a spec that the toolchain accepts, or :class:`Rejected`.

    Refusals that a valid generator must expect -- a CodegenError (an intermediate wider than 64
    bits) or a ParameterError (an unrepresentable parameter) -- are ``Rejected("codegen" |
    "parameter")``; any other :class:`~mbd.errors.MbdError` is ``Rejected("generator:<Error>")``
    (the generator drew a diagram it meant to be valid: its own defect, counted apart). Anything
    else -- an exception that is not an MbdError -- propagates: that is a toolchain crash."""
    from codegen.cprint import print_component
    from mbd.compiler import component_interface

    try:
        comp = build_component(spec)
        program = component_interface(comp, "fixed").program
        print_component(program, _fuzz_profile(), comp_path=comp.path)
    except CodegenError as e:
        raise Rejected("codegen", str(e)) from None
    except ParameterError as e:
        raise Rejected("parameter", str(e)) from None
    except MbdError as e:
        raise Rejected(f"generator:{type(e).__name__}", str(e)) from None
    return comp, program


def random_valid_spec(rng: Any, max_blocks: int = 12, name: str = "fuzz",
                      rejected: Counter | None = None, max_tries: int = 500) -> dict:
    """Draw specs until the toolchain accepts one; every refusal is counted in ``rejected``."""
    r = _as_random(rng)
    for _ in range(max_tries):
        spec = random_spec(r, max_blocks, name)
        try:
            validate(spec)
        except Rejected as e:
            if rejected is not None:
                rejected[e.reason] += 1
            continue
        return spec
    raise RuntimeError(f"no valid diagram in {max_tries} draws")


def random_component(rng: Any, max_blocks: int = 12, name: str = "fuzz", rejected: Counter | None = None):
    """A random valid controller component; its spec is ``component.fuzz_spec``. Draws the
    toolchain refuses (CodegenError, ParameterError) are redrawn and counted in ``rejected``."""
    spec = random_valid_spec(rng, max_blocks, name, rejected)
    comp = build_component(spec)
    comp.fuzz_spec = spec
    return comp


# ===================================================================== building C (cffi)
def _cdef(header: str) -> str:
    """The declarations of a generated header, for cffi (comments and preprocessor lines removed)."""
    text = re.sub(r"/\*.*?\*/", "", header, flags=re.S)
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))


def build_extension(module: str, cdef: str, source: str, workdir: Path, include_dirs: Sequence[str],
                    flags: Sequence[str], cc: str = "gcc") -> tuple[Any, Any]:
    """Compile ``source`` (one translation unit) with cffi in API mode and import it: ``(ffi, lib)``.

    ``cc`` is ``gcc`` or ``clang`` (clang links its sanitizer runtime as a shared library, found by
    an rpath). The one place this module touches the compiler, so that it can be switched to
    ``sil.build``."""
    import subprocess

    import cffi

    link = list(flags)
    saved = {k: os.environ.get(k) for k in ("CC", "LDSHARED")}
    if cc == "clang":
        if any(f.startswith("-fsanitize") for f in flags):
            res = subprocess.run(["clang", "-print-resource-dir"], capture_output=True, text=True, check=True)
            link += ["-shared-libsan", f"-Wl,-rpath,{Path(res.stdout.strip()) / 'lib' / 'linux'}"]
        os.environ["CC"], os.environ["LDSHARED"] = "clang", "clang -shared"
    elif cc != "gcc":
        raise ValueError(f"unknown compiler {cc!r}")
    ffi = cffi.FFI()
    ffi.cdef(cdef)
    ffi.set_source(module, source, include_dirs=list(include_dirs),
                   extra_compile_args=[*BUILD_FLAGS, *flags], extra_link_args=link)
    try:
        so = ffi.compile(tmpdir=str(workdir), verbose=False)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    spec = importlib.util.spec_from_file_location(module, so)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.ffi, mod.lib


def _one_unit(folder: Path, codes: Sequence[Any]) -> str:
    """Every component's ``.c`` included into one translation unit. Each ``.c`` defines its lookup
    tables as ``static`` functions ``mbd_lut_<i>``; they are renamed per component by macros, so
    the generated files are compiled exactly as they are."""
    lines = []
    for code in codes:
        luts = [f"mbd_lut_{i + 1}" for i in range(len(code.tables))]
        lines += [f"#define {n} {code.name}__{n}" for n in luts]
        lines.append(f'#include "{code.name}.c"')
        lines += [f"#undef {n}" for n in luts]
    return "\n".join(lines) + "\n"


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
    values (-8..8)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    cols = {}
    for name, v, _ in program.inputs:
        t = v.type
        lo, hi = t.min_stored, t.max_stored
        col = rng.integers(lo, hi + 1, size=steps, dtype=np.int64)
        kind = rng.random(steps)
        extremes = np.array(sorted({lo, hi, 0, max(lo, -1), min(hi, 1)}), dtype=np.int64)
        mask = kind < 0.05
        col[mask] = rng.choice(extremes, size=int(mask.sum()))
        if t.word > 2:
            mask = (kind >= 0.05) & (kind < 0.15)
            k = rng.integers(1, t.word, size=steps, dtype=np.int64)
            tied = (col >> k << k) | (np.int64(1) << (k - 1))
            col[mask] = np.clip(tied, lo, hi)[mask]
            mask = (kind >= 0.15) & (kind < 0.2)
            col[mask] = np.clip(rng.integers(-8, 9, size=steps, dtype=np.int64), lo, hi)[mask]
        cols[name] = col.tolist()
    return cols


def step_and_compare(ffi: Any, lib: Any, code: Any, program: Any, steps: int, seed: int,
                     name: str = "") -> Result:
    """Step the built C of one component and MIL-fixed with the same random inputs; the first
    output or state that differs ends the run (a :class:`Result` with the divergence)."""
    from mbd.pybackend import compile_component_step

    ref = compile_component_step(program)
    c = code.name
    ins, outs, state = ffi.new(f"{c}_in_t *"), ffi.new(f"{c}_out_t *"), ffi.new(f"{c}_state_t *")
    cal = ffi.new(f"{c}_cal_t *", getattr(lib, f"{c}_cal_default"))  # a copy, as an ECU would tune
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
    if got != list(S):
        i = next(j for j, (a, b) in enumerate(zip(got, S)) if a != b)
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
                if gv != value:
                    res.status, res.steps, res.compared = "mismatch", k + 1, compared
                    res.divergence = {"step": k, "rate": code.rates[ri].suffix, "what": "output", "signal": port,
                                      "c": _plain(gv), "mil": _plain(value), "type": out_types[port],
                                      "inputs": {p: values[p] for p in values}}
                    return res
                compared += 1
            got = [getattr(state, f) for f in st_fields]
            if got != S:
                i = next(j for j, (a, b) in enumerate(zip(got, S)) if a != b)
                res.status, res.steps, res.compared = "mismatch", k + 1, compared
                res.divergence = {"step": k, "rate": code.rates[ri].suffix, "what": "state", "signal": st_labels[i],
                                  "c": _plain(got[i]), "mil": _plain(S[i]), "type": st_types[i],
                                  "inputs": {p: values[p] for p in values}}
                return res
            compared += len(st_fields)
    res.steps, res.compared = steps, compared
    return res


def _plain(v: Any) -> Any:
    return int(v) if isinstance(v, bool) else v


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
            codes, ffi, lib, folder = _build(job, items)
        except Exception:
            conn.send(("build_error", traceback.format_exc()))
            return
        from mbd.compiler import component_interface
        for i, (item, code) in enumerate(zip(items, codes)):
            conn.send(("start", i))
            try:
                program = component_interface(item.build(), "fixed").program
                res = step_and_compare(ffi, lib, code, program, job.steps, item.seed, item.name)
            except Exception:
                res = Result(item.name, "error", message=traceback.format_exc(), seed=item.seed)
            conn.send(("result", i, dataclasses.asdict(res)))
        conn.send(("done",))
    except Exception:
        conn.send(("fatal", traceback.format_exc()))
    finally:
        conn.close()


def _build(job: _Job, items: Sequence[_Item]) -> tuple[list[Any], Any, Any, Path]:
    """Generate one ECU holding every item's component (the real packaging), then build all of
    their ``.c`` files as one translation unit into one cffi module."""
    from codegen.package import generate_ecu
    from models.ecus import ECU, ECUComponent

    profile = _fuzz_profile(job.profile)
    ecu = ECU(job.batch, profile, tuple(ECUComponent(it.build) for it in items))
    gen = generate_ecu(ecu, job.workdir)
    codes = list(gen.components)
    if job.mutate is not None:
        for code in codes:
            p = gen.path / f"{code.name}.c"
            p.write_text(job.mutate(code.name, p.read_text()))
    cdef = "\n".join(_cdef((gen.path / f"{code.name}.h").read_text()) for code in codes)
    module = f"_fuzz_{job.batch}_{uuid.uuid4().hex[:8]}"
    build_dir = Path(job.workdir) / "build"
    build_dir.mkdir(exist_ok=True)
    ffi, lib = build_extension(module, cdef, _one_unit(gen.path, codes), build_dir, [str(gen.path)], job.flags,
                               job.compiler)
    return codes, ffi, lib, gen.path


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
             on_items: Callable[[_Job, list[_Item], dict], None] | None = None) -> list[Result]:
    """Run jobs on up to ``processes`` worker processes; a worker that dies (a UBSan report ends
    it) is replaced by one that resumes its batch after the component it was running."""
    ctx = _context()
    queue = list(jobs)
    queue.reverse()
    running: list[_Running] = []
    results: list[Result] = []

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
                results.append(Result(it.name, "build_error", message=run.build_error + "\n" + log[-4000:],
                                      spec=it.spec, seed=it.seed))
            return
        done = sorted(run.results)
        results.extend(run.results[i] for i in done)
        if items and len(done) == len(items):
            return
        if not items:  # died before it had its items
            results.append(Result(run.job.batch, "error", message=(run.fatal or "") + log[-4000:]))
            return
        bad = run.started if run.started is not None and run.started not in run.results else \
            (max(done) + 1 if done else 0)
        it = items[bad]
        status = "sanitizer" if "runtime error" in log else ("timeout" if run.fatal == "timeout" else "error")
        report = log[max(0, log.find("runtime error") - 300):] if status == "sanitizer" else log[-4000:]
        results.append(Result(it.name, status, message=(run.fatal or "") + report[-6000:], spec=it.spec,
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
                mutate: Callable[[str, str], str] | None = None) -> list[Result]:
    """Check every spec with inputs from ``seed`` (one for all, or one per spec); results in the
    order of ``specs``. Every spec is renamed ``<name>_<i>`` so that one C unit can hold them."""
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
                 mutate=mutate)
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
    rejected_by: dict = field(default_factory=dict)
    kinds: dict = field(default_factory=dict)
    failures: list = field(default_factory=list)
    seconds: float = 0.0

    @property
    def failed(self) -> int:
        return self.mismatches + self.sanitizer + self.errors

    def __str__(self) -> str:
        rej = ", ".join(f"{k} {v}" for k, v in sorted(self.rejected_by.items()))
        text = (f"differential: {self.diagrams} diagrams, {self.blocks} blocks, {self.steps} steps, "
                f"{self.compared} values compared; {self.mismatches} mismatches, {self.sanitizer} sanitizer "
                f"reports, {self.errors} errors; {self.rejected} draws rejected ({rej or 'none'}); "
                f"{self.seconds:.1f} s")
        for f in self.failures[:10]:
            text += "\n  " + f.describe()
        return text


def run_campaign(n: int, seed: int = 0, steps: int = 300, *, max_blocks: int = 12, batch_size: int = 20,
                 processes: int = 2, workdir: "str | Path | None" = None, keep: bool = False,
                 profiles: Sequence[str] = ("host", "host", "host_logical_shift"),
                 compilers: Sequence[str] | None = None) -> Summary:
    """``n`` random diagrams from ``seed``, each checked over ``steps`` base ticks; batches of
    ``batch_size`` are drawn, generated, built and run by ``processes`` workers. The batches
    cycle through ``profiles`` (the plain host, and the host without arithmetic right shifts)
    and ``compilers`` (default: gcc, and clang if it is installed, each with its own UBSan)."""
    t0 = time.monotonic()
    if compilers is None:
        compilers = ("gcc", "clang") if shutil.which("clang") else ("gcc",)
    base = _workdir(workdir)
    summary = Summary()
    rejected: Counter = Counter()
    kinds: Counter = Counter()

    def on_items(job: _Job, items: list[_Item], rej: dict) -> None:
        rejected.update(rej)
        for it in items:
            kinds.update(b["kind"] for b in it.spec["blocks"])

    jobs = []
    for j, first in enumerate(range(0, n, batch_size)):
        count = min(batch_size, n - first)
        jobs.append(_Job(f"fz{j}", steps, str(base / f"fz{j}"), profiles[j % len(profiles)],
                         compilers[j % len(compilers)], draw=(f"{seed}:{j}", count, max_blocks, first)))
    try:
        results = run_jobs(jobs, processes, on_items=on_items)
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
        elif not res.ok:
            summary.errors += 1
        if not res.ok:
            summary.failures.append(res)
    summary.rejected = sum(rejected.values())
    summary.rejected_by = dict(rejected)
    summary.kinds = dict(kinds)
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
                types[b["name"]] = infer_out_type(b["kind"], b["args"], [t for t in ins if t is not None])
            except (IndexError, ValueError, MbdError):
                pass
    return types


def _without_block(spec: dict, i: int, replacement: str | None) -> dict | None:
    s = copy.deepcopy(spec)
    blk = s["blocks"].pop(i)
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
    # 6. simpler interface types
    for j, ip in enumerate(spec["inports"]):
        for t in _SIMPLE_TYPES:
            if ip["type"] != t:
                c = copy.deepcopy(spec)
                c["inports"][j]["type"] = t
                yield c


_SIMPLIFY = {"rnd": "floor", "ovf": "saturate", "dtype": None, "acc_type": None, "param_type": None,
             "state_type": None, "coef_type": None, "bp_type": None, "table_type": None, "tunable": None,
             "lower": None, "upper": None, "delay": None, "anti_windup": None, "kb": None}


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
                 profile: str = "host"):
        self.status, self.steps, self.seed, self.exception = status, steps, seed, exception
        self.processes, self.profile = processes, profile

    def __call__(self, spec: dict) -> bool:
        return self.many([spec])[0]

    def many(self, specs: Sequence[dict]) -> list[bool]:
        verdicts: list[bool | None] = []
        valid = []
        for s in specs:
            try:
                validate(s)
            except Rejected:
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
            results = iter(check_specs(valid, self.steps, self.seed, processes=self.processes, profile=self.profile))
            verdicts = [next(results).status == self.status if v is None else v for v in verdicts]
        return [bool(v) for v in verdicts]


# ===================================================================== regressions
def save_regression(spec: dict, result: Result, reason: str, *, xfail: bool = True, steps: int | None = None,
                    folder: "str | Path" = REGRESSIONS, name: str | None = None) -> Path:
    """Keep a (shrunk) failing spec as a JSON regression that the tests replay every run."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    name = name or f"{result.status}_{spec['name']}"
    path = folder / f"{name}.json"
    data = {"name": name, "reason": reason, "xfail": xfail, "status": result.status,
            "steps": steps or max(result.steps, 1), "seed": result.seed, "divergence": result.divergence,
            "message": result.message[-3000:] if result.message else "", "spec": spec}
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    return path


def load_regressions(folder: "str | Path" = REGRESSIONS) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted(Path(folder).glob("*.json"))]


__all__ = ["random_spec", "random_valid_spec", "random_component", "build_component", "validate", "Rejected",
           "check_component", "check_spec", "check_specs", "step_and_compare", "Result", "Summary",
           "run_campaign", "shrink", "FailurePredicate", "save_regression", "load_regressions", "build_extension"]
