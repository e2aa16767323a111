"""Blocks: typed ports, a sample time, parameters, states, direct feedthrough, and a lowering.

A block never simulates itself. It *lowers* to step-IR operations through a :class:`~mbd.builder.Builder`:

* :meth:`Block.output` emits the ops that compute its outputs from its inputs and states;
* :meth:`Block.update` emits the discrete state updates (run after every output of the tick);
* :meth:`Block.derivatives` emits the time derivatives of its continuous states.

Only the inputs named in :attr:`Block.feedthrough` may be read by :meth:`output`; the others are
passed to :meth:`update` and :meth:`derivatives` only. This is what breaks loops through delays and
integrators, and what the algebraic-loop check is built on.
"""
from __future__ import annotations

import inspect
import math
import sys
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from types import MappingProxyType
from enum import StrEnum
from typing import TYPE_CHECKING, Any, ClassVar, Union

from mbd.errors import BlockClassError, DataTypeError, DiagramError, ParameterError
from mbd.types import DataType, parse_type

if TYPE_CHECKING:
    from mbd.builder import Builder
    from mbd.ir import Var

class SampleKind(StrEnum):
    """The kinds of sample time (:class:`SampleTime`); a member equals its string."""

    CONTINUOUS = "continuous"
    DISCRETE = "discrete"
    INHERITED = "inherited"
    CONSTANT = "constant"


def seconds_to_fraction(x: "float | int | Fraction") -> Fraction:
    """A number of seconds as the exact fraction the user meant.

    A :class:`~fractions.Fraction` or an ``int`` is taken as is. A float is read as the shortest
    decimal that prints it (``repr``), then replaced by the fraction of smallest denominator, at
    most ``10**9``, closest to it: ``0.01 -> 1/100``, ``3*0.1`` (``0.30000000000000004``)
    ``-> 3/10``, ``1/3 -> 1/3``. So two floats meant as the same duration (a rounding of float
    arithmetic apart) give the same fraction."""
    if isinstance(x, Fraction):
        return x
    if isinstance(x, int) and not isinstance(x, bool):
        return Fraction(x)
    return Fraction(repr(float(x))).limit_denominator(10**9)


def _one_of(what: str, value: "float | Fraction | None", exact: "Fraction | None") -> "float | Fraction":
    """The ``what`` of a SampleTime given as seconds or as its exact field (0 if neither)."""
    if exact is None:
        return 0 if value is None else value
    if value is not None and seconds_to_fraction(value) != exact:
        raise ParameterError(f"sample {what} given twice: {value!r} and exact_{what}={exact} (to change it "
                             f"with dataclasses.replace, pass exact_{what}=)")
    return exact


@dataclass(frozen=True, init=False)
class SampleTime:
    """When a block runs: ``continuous``, ``discrete`` (period and offset, seconds), ``inherited``
    (from its inputs, or from the component it sits in) or ``constant`` (once, before the run).

    A discrete period and offset are held **exactly**, as fractions of a second
    (:attr:`exact_period`, :attr:`exact_offset`, made by :func:`seconds_to_fraction`); with the
    kind they alone define equality and hashing, so ``discrete(0.3) == discrete(3 * 0.1)``, and
    :meth:`rank` orders rates exactly. :attr:`period` and :attr:`offset` are the floats nearest
    those fractions (seconds), for display and for arithmetic that may round: never decide
    whether two rates are one by comparing them."""

    kind: SampleKind
    exact_period: Fraction
    exact_offset: Fraction

    def __init__(self, kind: "SampleKind | str", period: "float | Fraction | None" = None,
                 offset: "float | Fraction | None" = None, *,
                 exact_period: Fraction | None = None, exact_offset: Fraction | None = None) -> None:
        # the exact_* keywords (the field names) make dataclasses.replace work, which passes them
        # along; a period or offset given beside a different exact one is refused, so that
        # replace(ts, period=...) cannot be silently ignored
        period = _one_of("period", period, exact_period)
        offset = _one_of("offset", offset, exact_offset)
        try:
            kind = SampleKind(kind)
        except ValueError:
            raise ParameterError(f"unknown sample time kind {kind!r}; expected one of {', '.join(SampleKind)}",
                                 field="sample_time") from None
        if kind == "discrete":
            for what, v in (("period", period), ("offset", offset)):
                if not isinstance(v, Fraction) and not math.isfinite(float(v)):
                    raise ParameterError(f"a discrete sample time needs a finite {what}, got {v}")
            p, o = seconds_to_fraction(period), seconds_to_fraction(offset)
            if not p > 0:
                raise ParameterError(f"a discrete sample time needs a positive period, got {period}"
                                     + (" (below the resolution of 1e-9 s)" if float(period) > 0 else ""))
            if not 0 <= o < p:
                raise ParameterError(f"sample offset {offset} must lie in [0, period={period})")
            # a float that no such fraction matches to 1e-12 (relative) would be quietly changed
            for what, v, exact in (("period", period, p), ("offset", offset, o)):
                if not isinstance(v, (Fraction, int)) and abs(float(exact) - float(v)) > 1e-12 * abs(float(v)):
                    raise ParameterError(
                        f"sample {what} {float(v)!r} s is not a fraction of a second with a denominator of "
                        f"at most 10**9 (the nearest is {exact}); give it as a fractions.Fraction")
        else:
            p = o = Fraction(0)
        object.__setattr__(self, "kind", kind)
        object.__setattr__(self, "exact_period", p)
        object.__setattr__(self, "exact_offset", o)

    @property
    def period(self) -> float:
        """The period in seconds: the float nearest :attr:`exact_period` (0 unless discrete)."""
        return float(self.exact_period)

    @property
    def offset(self) -> float:
        """The offset in seconds: the float nearest :attr:`exact_offset` (0 unless discrete)."""
        return float(self.exact_offset)

    @property
    def is_discrete(self) -> bool:
        return self.kind == "discrete"

    def rank(self) -> tuple[int, Fraction, Fraction]:
        """The exact order of rates: constant, then discrete by period then offset (fastest
        first), then continuous; inherited last."""
        order = {"constant": 0, "discrete": 1, "continuous": 2, "inherited": 3}
        return (order[self.kind], self.exact_period, self.exact_offset)

    def __str__(self) -> str:
        if self.kind == "discrete":
            return f"discrete({self.period:g} s{', offset ' + format(self.offset, 'g') + ' s' if self.offset else ''})"
        return self.kind.value


#: what a block's ``sample_time`` argument may be (see :func:`as_sample_time`)
SampleTimeLike = Union[SampleTime, float, Fraction, "tuple[float | Fraction, float | Fraction]", None]

CONTINUOUS = SampleTime("continuous")
INHERITED = SampleTime("inherited")
CONSTANT = SampleTime("constant")


def discrete(period: "float | Fraction", offset: "float | Fraction" = 0) -> SampleTime:
    """A discrete sample time; ``period`` and ``offset`` in seconds (floats or exact fractions)."""
    return SampleTime("discrete", period, offset)


def as_sample_time(ts: SampleTimeLike) -> SampleTime:
    """``None`` -> inherited, ``0`` -> continuous, ``inf`` -> constant, ``p > 0`` -> discrete(p),
    ``(p, o)`` -> discrete(p, offset o)."""
    if ts is None:
        return INHERITED
    if isinstance(ts, SampleTime):
        return ts
    if isinstance(ts, tuple):
        return discrete(*ts)
    if isinstance(ts, Fraction):
        return CONTINUOUS if ts == 0 else discrete(ts)
    f = float(ts)
    if f == 0:
        return CONTINUOUS
    if math.isinf(f):
        return CONSTANT
    return discrete(ts)


@dataclass
class Port:
    """A scalar port. ``dtype`` None means inherited; on an input it means "any type"."""

    name: str
    dtype: DataType | None = None
    unit: str | None = None

    def __post_init__(self) -> None:
        if self.dtype is not None:
            self.dtype = parse_type(self.dtype)


@dataclass
class Calibration:
    """A tunable parameter declared by a block. ``dtype`` None: chosen from the value's magnitude
    (16-bit, best precision) inside fixed-point components, double elsewhere."""

    value: float
    dtype: DataType | None = None
    unit: str | None = None
    description: str = ""


class PortRef:
    """A reference to one port of one block, as used by :meth:`Diagram.connect`."""

    __slots__ = ("block", "name", "is_output")

    def __init__(self, block: "Block", name: str, is_output: bool):
        self.block, self.name, self.is_output = block, name, is_output

    def __rshift__(self, other: Any) -> Any:
        parent = self.block.parent
        if parent is None:
            raise DiagramError("cannot connect a block that was not added to a diagram", self.block.path)
        parent.connect(self, other)
        return other

    def __repr__(self) -> str:
        return f"{self.block.path}.{'out' if self.is_output else 'inp'}.{self.name}"


class _PortNamespace:
    """``block.out.v`` / ``block.inp["u"]``: attribute access to a block's ports."""

    __slots__ = ("_block", "_outputs")

    def __init__(self, block: "Block", outputs: bool):
        self._block, self._outputs = block, outputs

    def __getattr__(self, name: str) -> PortRef:
        return self[name]

    def __getitem__(self, name: str) -> PortRef:
        ports = self._block.outputs if self._outputs else self._block.inputs
        if not any(p.name == name for p in ports):
            kind = "output" if self._outputs else "input"
            names = ", ".join(p.name for p in ports) or "none"
            raise DiagramError(f"has no {kind} port {name!r} (it has: {names})", self._block.path)
        return PortRef(self._block, name, self._outputs)

    def __iter__(self) -> Iterator[PortRef]:
        ports = self._block.outputs if self._outputs else self._block.inputs
        return iter(PortRef(self._block, p.name, self._outputs) for p in ports)


@dataclass(frozen=True)
class CheckContext:
    """What the compiler resolved for one block before it checks it; nothing of it is written
    onto the block (the compiled program keeps it, as Drake keeps resolved facts in a Context).

    ``path`` is the block's path, ``sample_time`` its resolved sample time,
    ``input_sample_times`` the resolved sample time of the signal driving each input, and
    ``in_component`` whether the block sits inside a :class:`~mbd.diagram.Component`."""

    path: str
    sample_time: SampleTime
    input_sample_times: Mapping[str, SampleTime] = field(default_factory=lambda: MappingProxyType({}))
    in_component: bool = False


def _frozen(values: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(dict(values))


@dataclass(frozen=True)
class Checked:
    """What :meth:`Block.check` returns: ``values``, the block's structural parameters as it
    validated them (normalized: finite floats, checked lists, values derived from the resolved
    sample time), which its lowering reads through :meth:`~mbd.builder.Builder.structural`; and
    ``calibrations``, the calibrations it derives from resolved facts (``K*Ts`` needs the
    period), added to those it declared in ``__init__``."""

    values: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    calibrations: Mapping[str, Calibration] = field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", _frozen(self.values))
        object.__setattr__(self, "calibrations", _frozen(self.calibrations))


NOTHING_CHECKED = Checked()

#: the methods a subclass overrides, with the parameters (after ``self``) each must take
_OVERRIDES: dict[str, tuple[str, ...]] = {
    "output": ("b", "u"), "update": ("b", "u"), "derivatives": ("b", "u"),
    "check": ("ctx",), "output_types": ("input_types",),
}


def _positional_count(fn: Any) -> int | None:
    """The number of positional parameters of ``fn`` after ``self`` (None: takes ``*args``)."""
    params = list(inspect.signature(fn).parameters.values())[1:]
    if any(p.kind == p.VAR_POSITIONAL for p in params):
        return None
    return sum(1 for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD))


def _required_count(fn: Any) -> int:
    params = list(inspect.signature(fn).parameters.values())[1:]
    return sum(1 for p in params if p.default is p.empty and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD,
                                                                        p.KEYWORD_ONLY))


class Block:
    """Base class of every block.

    Subclasses set, in ``__init__``:

    * ``self.inputs`` / ``self.outputs``: lists of :class:`Port`;
    * ``self.sample_time``: a :class:`SampleTime` (default inherited);
    * ``self.feedthrough``: the names of the inputs that :meth:`output` reads (default: all);
    * ``self.calibrations``: name -> :class:`Calibration` (tunable parameters);
    * structural parameters as plain attributes (they are compile-time constants).

    and override :meth:`output` (and :meth:`update` / :meth:`derivatives` if they have state).
    Override :meth:`output_types` when an output type is derived from the input types, and
    :meth:`check` to validate (and normalize) structural parameters.

    A subclass whose declarations contradict its kind is refused when the class is defined
    (:meth:`__init_subclass__`, :class:`~mbd.errors.BlockClassError`): a class that defines
    :meth:`output`, :meth:`update` or :meth:`derivatives` needs a docstring (its semantics; a
    preset subclass that only sets parameters inherits them), the methods above must keep their parameters, a block with
    ``continuous_states`` must define :meth:`derivatives` and no :meth:`update`, a
    ``rate_transition`` block cannot have continuous states, the class flags must be bools, and a
    concrete block (one whose name does not start with ``_``, not a virtual diagram) must define
    :meth:`output`. What only an instance knows (port names, feedthrough) is checked by
    :meth:`check_declarations` when the block is added to a diagram.
    """

    #: True for blocks that model continuous time (integrators, plants); forbidden in components.
    continuous_states: ClassVar[bool] = False
    #: True for sources whose output depends on time; inherited ones default to continuous.
    time_dependent: ClassVar[bool] = False
    #: True for blocks through which a change of discrete rate is intended (RateTransition).
    rate_transition: ClassVar[bool] = False
    #: True for blocks the compiler flattens instead of lowering (diagrams, subsystems).
    virtual: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        where = f"{cls.__module__}.{cls.__qualname__}"

        def refuse(message: str) -> BlockClassError:
            return BlockClassError(f"block class {where}: {message}", field=cls.__qualname__)

        # A class that defines semantics (output, update or derivatives) must state them; a preset
        # of another block (``class HalfGain(Gain)`` with only an ``__init__``) inherits them.
        # Under ``python -OO`` docstrings are stripped, so there is nothing to check.
        defines = [m for m in ("output", "update", "derivatives") if m in cls.__dict__]
        if defines and sys.flags.optimize < 2 and not (cls.__dict__.get("__doc__") or "").strip():
            raise refuse(f"defines {', '.join(defines)} and so needs a docstring stating its semantics "
                         "(equations, rounding, state update order)")
        for flag in ("continuous_states", "time_dependent", "rate_transition", "virtual"):
            if not isinstance(getattr(cls, flag), bool):
                raise refuse(f"{flag} must be a bool, got {getattr(cls, flag)!r}")
        for name, params in _OVERRIDES.items():
            fn = cls.__dict__.get(name)
            if fn is None:
                continue
            if not callable(fn):
                raise refuse(f"{name} must be a method")
            n = _positional_count(fn)
            if (n is not None and n != len(params)) or _required_count(fn) > len(params):
                raise refuse(f"{name} must take (self, {', '.join(params)}), got {name}{inspect.signature(fn)}")
        if cls.continuous_states:
            if cls.derivatives is Block.derivatives:
                raise refuse("has continuous_states but defines no derivatives(self, b, u)")
            if cls.update is not Block.update:
                raise refuse("has continuous_states but defines a discrete update(); a continuous block "
                             "changes its states only through derivatives")
            if cls.rate_transition:
                raise refuse("a rate transition cannot have continuous states")
        if not cls.virtual and not cls.__name__.startswith("_") and cls.output is Block.output:
            raise refuse("defines no output(self, b, u)")

    def __init__(self, name: str | None = None, sample_time: SampleTimeLike = None) -> None:
        self.name: str = name or ""
        self.parent: Any = None
        self.inputs: list[Port] = []
        self.outputs: list[Port] = []
        self.sample_time: SampleTime = as_sample_time(sample_time)
        self.feedthrough: set[str] | None = None  # None: every input
        self.calibrations: dict[str, Calibration] = {}

    # ----------------------------------------------------------------- identity
    @property
    def path(self) -> str:
        if self.parent is None:
            return self.name or type(self).__name__.lower()
        return f"{self.parent.path}/{self.name}"

    @property
    def out(self) -> _PortNamespace:
        return _PortNamespace(self, True)

    @property
    def inp(self) -> _PortNamespace:
        return _PortNamespace(self, False)

    def __rshift__(self, other: Any) -> Any:
        return self.only_output() >> other

    def only_output(self) -> PortRef:
        if len(self.outputs) != 1:
            raise DiagramError(f"has {len(self.outputs)} outputs; name the port (block.out.<name>)", self.path)
        return PortRef(self, self.outputs[0].name, True)

    def only_input(self) -> PortRef:
        if len(self.inputs) != 1:
            raise DiagramError(f"has {len(self.inputs)} inputs; name the port (block.inp.<name>)", self.path)
        return PortRef(self, self.inputs[0].name, False)

    def input_port(self, name: str) -> Port:
        return next(p for p in self.inputs if p.name == name)

    def output_port(self, name: str) -> Port:
        return next(p for p in self.outputs if p.name == name)

    def direct_feedthrough(self) -> set[str]:
        return {p.name for p in self.inputs} if self.feedthrough is None else set(self.feedthrough)

    def check_declarations(self) -> None:
        """The instance's declarations agree with each other (called when the block is added to
        a diagram, before anything is lowered): ports are :class:`Port` lists with unique names,
        ``feedthrough`` names only inputs, ``sample_time`` is a :class:`SampleTime`, and a block
        with continuous states is not given a discrete or constant sample time. A
        :class:`~mbd.errors.DiagramError` names the block and the declaration."""
        for what in ("inputs", "outputs"):
            ports_ = getattr(self, what)
            if not isinstance(ports_, list) or not all(isinstance(p, Port) for p in ports_):
                raise DiagramError(f"{what} must be a list of Port, got {ports_!r}", self.path, field=what)
            if not unique(p.name for p in ports_):
                raise DiagramError(f"two {what} share a name: {[p.name for p in ports_]}", self.path, field=what)
        if not isinstance(self.sample_time, SampleTime):
            raise DiagramError(f"sample_time must be a SampleTime, got {self.sample_time!r}", self.path,
                               field="sample_time")
        if self.feedthrough is not None:
            unknown = sorted(set(self.feedthrough) - {p.name for p in self.inputs})
            if unknown:
                raise DiagramError(f"feedthrough names {unknown}, which are not inputs (the inputs are "
                                   f"{[p.name for p in self.inputs]})", self.path, field="feedthrough")
        if self.continuous_states and self.sample_time.kind in ("discrete", "constant"):
            raise DiagramError(f"has continuous states but a {self.sample_time} sample time", self.path,
                               field="sample_time")

    # ----------------------------------------------------------------- declarations
    def calibration(self, name: str, value: float, dtype: "DataType | str | None" = None,
                    unit: str | None = None, description: str = "") -> None:
        """Declare a tunable parameter (a bad ``dtype`` is a DataTypeError naming this block,
        the calibration and the type string)."""
        try:
            self.calibrations[name] = make_calibration(name, value, dtype, unit, description)
        except DataTypeError as e:
            raise DataTypeError(f"{self.path}: {e}", block_path=self.path, field=name) from None

    # ----------------------------------------------------------------- semantics (override)
    def output_types(self, input_types: dict[str, DataType | None]) -> dict[str, DataType | None]:
        """Output port types given the (possibly unknown) input types.

        Default: a declared output type; otherwise the type of the first input whose type is
        known (Simulink's "inherit via internal rule" for the simple blocks; "known" lets a type
        flow around a loop through a delay from whichever input is typed)."""
        first = next((input_types[p.name] for p in self.inputs if input_types.get(p.name) is not None), None)
        return {p.name: p.dtype if p.dtype is not None else first for p in self.outputs}

    def check(self, ctx: CheckContext) -> Checked:
        """Validate structural parameters once, at build time, after sample times are resolved
        (``ctx`` holds what was resolved), and return them normalized as a :class:`Checked`.
        Raise ParameterError naming ``ctx.path``. Never assign to the block: compiling the same
        diagram twice, or in both modes, must leave it as the user built it."""
        return NOTHING_CHECKED

    def output(self, b: "Builder", u: dict[str, "Var"]) -> dict[str, "Var"]:
        """Emit the ops computing every output from the feedthrough inputs ``u`` and the states;
        return the var of each output port."""
        raise NotImplementedError(f"{type(self).__name__}.output")

    def update(self, b: "Builder", u: dict[str, "Var"]) -> None:
        """Discrete state update; default: stateless."""

    def derivatives(self, b: "Builder", u: dict[str, "Var"]) -> None:
        """Continuous state derivatives; default: none."""

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.path}>"


def make_calibration(name: str, value: float, dtype: "DataType | str | None" = None,
                     unit: str | None = None, description: str = "") -> Calibration:
    """A :class:`Calibration` of finite real ``value`` (a ParameterError names ``name`` otherwise)."""
    if not math.isfinite(float(value)):
        raise ParameterError(f"calibration {name!r} must be finite, got {value!r}", field=name)
    try:
        t = parse_type(dtype) if dtype is not None else None
    except DataTypeError as e:
        raise DataTypeError(f"calibration {name!r}: dtype: {e}", field=name) from None
    return Calibration(float(value), t, unit, description)


def ports(*specs: "str | Port | tuple[Any, ...]", unit: str | None = None) -> list[Port]:
    """Shorthand: ``ports("u", ("y", "int16"), Port(...))``."""
    out: list[Port] = []
    for s in specs:
        if isinstance(s, Port):
            out.append(s)
        elif isinstance(s, tuple):
            out.append(Port(*s))
        else:
            out.append(Port(s, None, unit))
    return out


def unique(names: Iterable[str]) -> bool:
    seen: set[str] = set()
    for n in names:
        if n in seen:
            return False
        seen.add(n)
    return True
