"""Discrete blocks: delays, integrator, transfer function, state space, PID, zero-order hold and
rate transition.

Common rules
------------
* **Sample time.** ``sample_time=None`` (the default) is *inherited*: inside a
  :class:`~mbd.diagram.Component` the block runs at the component's rate; elsewhere it takes the
  rate of its inputs. Blocks whose equations use the sample period ``Ts`` (DiscreteIntegrator,
  DiscretePID) need it when they are lowered: it is the resolved sample period of the block (its
  own ``sample_time``, the enclosing component's, or that of its discrete inputs); anything that
  does not resolve to one discrete rate is a ParameterError naming the block.
* **State update order.** Within one tick every output of the tick is computed first, then the
  updates of the due rate group; all state writes of a group take effect together at the end
  (``docs/simulation.md``), so the ``x[k+1] = ...`` equations below read the states of step ``k``.
* **Fixed point.** Every product and sum is exact and then converted, once per IR operation, with
  the block's ``rnd`` (default floor) and ``ovf`` (default saturate). Constant parameters are
  quantized offline to nearest with saturation (a 16-bit type of best precision unless a type is
  given). Inside a component simulated in float mode every fixed-point type is double and every
  parameter keeps its ideal value, so the equations then hold in double.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from mbd.block import (Block, Calibration, CheckContext, Checked, Port, SampleTimeLike,
                       make_calibration, seconds_to_fraction)
from mbd.blocks._common import (block_type, check_modes, fail, opt_real_number, opt_type, real_number,
                                representable)
from mbd.blocks._linear import (LinearSystem, LinearTypes, control_system, linear_row, make_ss, normalize_tf,
                                setup_linear_ports, system_dt, tf_from_control, tf_to_ss)
from mbd.errors import ParameterError
from mbd.types import DOUBLE, INT32, DataType, fixdt

if TYPE_CHECKING:
    from mbd.builder import Builder
    from mbd.ir import State, Var

__all__ = ["UnitDelay", "Delay", "DiscreteIntegrator", "DiscreteTransferFunction", "DiscreteStateSpace",
           "DiscretePID", "ZeroOrderHold", "RateTransition"]


# ===================================================================== helpers




def _check_limits(block: Block, lower: float | None, upper: float | None) -> None:
    if lower is not None and upper is not None and not lower < upper:
        raise fail(block, f"needs lower < upper, got lower={lower!r}, upper={upper!r}")


def _declared_period(block: Block, ctx: CheckContext) -> float:
    """The sample period of a block whose equations use ``Ts`` (see the module docstring)."""
    ts = ctx.sample_time
    if not ts.is_discrete:
        raise fail(block, f"{type(block).__name__} uses its sample period, so it must run at one discrete rate "
                    f"(it has a {ts} sample time): give it sample_time=<period> or place it inside a Component")
    return ts.period


def _lowering_period(b: Builder, block: Block, expected: float) -> float:
    """``Ts`` at lowering time; the calibrations derived from it in ``check`` used the same one."""
    if b.period != expected:
        raise fail(block, f"internal: lowered at a period of {b.period} s, but the block's parameters "
                    f"were derived for {expected} s")
    return expected


def _const_param(b: Builder, name: str, value: float, t: DataType | None, like: DataType) -> Var:
    """A structural parameter as a constant quantized offline to nearest, in ``t``; ``t`` None:
    the floating type ``like`` if ``like`` is floating, else the 16-bit type of best precision.
    The Builder reports the precision loss (``Builder.parameter``)."""
    if t is None and like.is_float:
        t = like
    return b.parameter(name, value, t)


def _int_bits(t: DataType) -> int:
    return t.word - (1 if t.signed else 0) - t.frac


def _derived_acc_type(out: DataType) -> DataType:
    """A 32-bit signed accumulator with two more integer bits than ``out`` (floats: ``out``)."""
    if out.is_float:
        return out
    return fixdt(True, 32, 29 - _int_bits(out))


def _clamp(b: Builder, x: Var, lower: float | None, upper: float | None, t: DataType, rnd: str) -> Var:
    if lower is not None:
        x = b.max(x, b.const(lower, t, "lower"), t, rnd, "saturate")
    if upper is not None:
        x = b.min(x, b.const(upper, t, "upper"), t, rnd, "saturate")
    return x


# ===================================================================== delays
class UnitDelay(Block):
    """``y[k] = x[k]``, ``x[k+1] = u[k]``, ``x[0] = initial``. No direct feedthrough.

    The state has the output type: ``dtype`` if given (then the input must have that type), else
    the input's type. ``initial`` is quantized to it (nearest). Like every block with discrete
    states it must resolve to a discrete rate (an inherited one taken from a continuous input is
    an error)."""

    def __init__(self, initial: float = 0.0, dtype: "DataType | str | None" = None, name: str | None = None,
                 sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.initial = float(initial)
        t = opt_type(dtype)
        self.inputs = [Port("u", t)]
        self.outputs = [Port("y", t)]
        self.feedthrough = set()

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        x = b.state("x", b.out_type("y"), self.initial)
        return {"y": b.read(x)}

    def update(self, b: Builder, u: dict[str, Var]) -> None:
        x = b.state("x", b.out_type("y"), self.initial)
        b.update(x, u["u"])


class Delay(Block):
    """``y[k] = u[k - n]`` (``z^-n``) with ``n >= 1`` states, each starting at ``initial``.

    States ``x1 .. xn`` (``x1`` the newest): ``y[k] = xn[k]``; update ``x1[k+1] = u[k]``,
    ``xi[k+1] = x(i-1)[k]`` for ``i = 2..n``, so ``y[k] = initial`` for ``k < n``. No direct
    feedthrough. The states have the output type: ``dtype`` if given (then the input must have
    that type), else the input's type; ``initial`` is quantized to it (nearest)."""

    def __init__(self, n: int = 1, initial: float = 0.0, dtype: "DataType | str | None" = None,
                 name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.n = n
        self.initial = initial
        t = block_type(self.path, "dtype", dtype)
        self.inputs = [Port("u", t)]
        self.outputs = [Port("y", t)]
        self.feedthrough = set()

    def check(self, ctx: CheckContext) -> Checked:
        if isinstance(self.n, bool) or not isinstance(self.n, (int, np.integer)) or self.n < 1:
            raise fail(self, f"Delay length n must be an integer >= 1, got {self.n!r}")
        return Checked({"initial": real_number(self, "initial", self.initial)})

    def _states(self, b: Builder) -> list[State]:
        t = b.out_type("y")
        return [b.state(f"x{i + 1}", t, b.structural("initial")) for i in range(int(self.n))]

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        return {"y": b.read(self._states(b)[-1])}

    def update(self, b: Builder, u: dict[str, Var]) -> None:
        xs = self._states(b)
        olds = [b.read(x) for x in xs[:-1]]
        b.update(xs[0], u["u"])
        for x, prev in zip(xs[1:], olds):
            b.update(x, prev)


# ===================================================================== integrator
class DiscreteIntegrator(Block):
    """Discrete-time integrator ``y ~ K * integral(u)`` by forward or backward Euler.

    With ``Ts`` the block's resolved sample period and ``c = K*Ts`` (**one** parameter: in fixed
    point the product ``K*Ts`` is quantized once, to nearest, in ``param_type`` or the 16-bit
    type of best precision), and ``clamp(v) = min(max(v, lower), upper)`` (a missing limit is no
    bound):

    * ``method="forward"`` (no direct feedthrough)::

          y[k]   = x[k]
          x[k+1] = clamp(x[k] + c*u[k]),          x[0] = initial

    * ``method="backward"`` (direct feedthrough; the state holds the previous output)::

          y[k]   = clamp(x[k-1] + c*u[k]),        x[-1] = initial
          x[k]   = y[k]

      so the first output is ``initial + c*u[0]`` (the transfer function is ``c z/(z-1)``).

    Limits implement Simulink's "limit output" with clamping anti-windup: the *state* itself is
    clamped to ``[lower, upper]``, so it never winds up beyond a limit and leaves it as soon as
    ``u`` changes sign. ``initial`` must lie within the limits.

    Fixed point: the state and the output have the output type ``dtype`` (default: the input's
    type). ``c*u`` is exact, then converted to the state type with ``rnd``/``ovf``; the sum
    ``x + c*u`` is exact and converted with ``ovf``; the limits are quantized to the state type
    (nearest). ``tunable=True`` makes ``c`` the calibration ``k_ts`` (its real value is ``K*Ts``).
    """

    def __init__(self, gain: float = 1.0, method: str = "forward", initial: float = 0.0,
                 lower: float | None = None, upper: float | None = None,
                 dtype: "DataType | str | None" = None, param_type: "DataType | str | None" = None,
                 rnd: str = "floor", ovf: str = "saturate", tunable: bool = False,
                 name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.gain, self.method, self.initial = gain, method, initial
        self.lower, self.upper = lower, upper
        self.param_type = block_type(self.path, "param_type", param_type)
        self.rnd, self.ovf = rnd, ovf
        self.tunable = bool(tunable)
        self.inputs = [Port("u")]
        self.outputs = [Port("y", block_type(self.path, "dtype", dtype))]
        self.feedthrough = {"u"} if method == "backward" else set()

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        if self.method not in ("forward", "backward"):
            raise fail(self, f"method must be 'forward' or 'backward' (Euler), got {self.method!r}")
        gain = real_number(self, "gain", self.gain)
        initial = real_number(self, "initial", self.initial)
        lower = opt_real_number(self, "lower", self.lower)
        upper = opt_real_number(self, "upper", self.upper)
        _check_limits(self, lower, upper)
        if (lower is not None and initial < lower) or (upper is not None and initial > upper):
            raise fail(self, f"initial = {initial!r} lies outside the limits [{lower}, {upper}]")
        ts = _declared_period(self, ctx)
        if self.param_type is not None:
            representable(self.path, "K*Ts", gain * ts, self.param_type)
        cals: dict[str, Calibration] = {}
        if self.tunable:
            cals["k_ts"] = make_calibration("k_ts", gain * ts, self.param_type,
                                            description="integrator gain times sample period, K*Ts")
        return Checked({"gain": gain, "initial": initial, "lower": lower, "upper": upper, "ts": ts}, cals)

    def _c(self, b: Builder) -> Var:
        ts = _lowering_period(b, self, b.structural("ts"))
        if self.tunable:
            return b.param("k_ts")
        return _const_param(b, "k_ts", b.structural("gain") * ts, self.param_type, b.declared_out_type("y"))

    def _check_limit_types(self, b: Builder) -> None:
        for what in ("lower", "upper"):
            v = b.structural(what)
            if v is not None:
                representable(self.path, what, v, b.declared_out_type("y"))

    def _step(self, b: Builder, x: Var, u: Var) -> Var:
        t = b.out_type("y")
        inc = b.mul(self._c(b), u, t, self.rnd, self.ovf, hint="inc")
        s = b.add(x, inc, t, self.rnd, self.ovf)
        return _clamp(b, s, b.structural("lower"), b.structural("upper"), t, self.rnd)

    def _state(self, b: Builder) -> State:
        return b.state("x", b.out_type("y"), b.structural("initial"))

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        self._check_limit_types(b)
        x = b.read(self._state(b))
        if self.method == "forward":
            return {"y": x}
        y = self._step(b, x, u["u"])
        b.keep({"y": y})
        return {"y": y}

    def update(self, b: Builder, u: dict[str, Var]) -> None:
        st = self._state(b)
        if self.method == "forward":
            b.update(st, self._step(b, b.read(st), u["u"]))
        else:
            b.update(st, b.kept()["y"])


# ===================================================================== linear systems
class _DiscreteLinear(Block):
    """Shared lowering of ``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``.

    Malformed coefficients are reported by :meth:`check` (when the block's path is known); until
    then the block has the ports ``u`` and ``y``."""

    sys: LinearSystem
    input_names: list[str]
    output_names: list[str]
    _invalid: str | None
    _sys_dt: float | None

    def _setup_types(self, dtype: "DataType | str | None", state_type: "DataType | str | None",
                     coef_type: "DataType | str | None", acc_type: "DataType | str | None",
                     rnd: str, ovf: str) -> None:
        self.dtype = block_type(self.path, "dtype", dtype)
        self.state_type = block_type(self.path, "state_type", state_type)
        self.coef_type = block_type(self.path, "coef_type", coef_type)
        self.acc_type = block_type(self.path, "acc_type", acc_type)
        self.rnd, self.ovf = rnd, ovf

    def _setup_ports(self, build: Callable[[], LinearSystem]) -> None:
        setup_linear_ports(self, build, self.dtype or DOUBLE, None)

    @staticmethod
    def _control_system(sys: Any, kind: str, other: str) -> tuple[Any, float | None]:
        """``(sys, dt)`` of a python-control system of ``kind`` (``dt`` None when unspecified)."""
        cs = control_system(sys)
        assert cs is not None
        if cs[0] != kind:
            want = "TransferFunction" if kind == "tf" else "StateSpace"
            raise ParameterError(f"expected a control.{want} (use {other} for the other kind)")
        dt = system_dt(cs[1])
        if dt == 0:
            raise ParameterError("the python-control system is continuous (dt=0); use the continuous "
                                 "TransferFunction/StateSpace block, or discretize it (control.sample_system)")
        return cs[1], (None if dt is True else float(dt))

    @staticmethod
    def _sample_time_of(dt: float | None, sample_time: Any) -> Any:
        """A python-control ``dt`` is the sample time unless one is given (checked to agree)."""
        if sample_time is None and dt is not None:
            return dt
        return sample_time

    def _check_dt(self, ctx: CheckContext) -> None:
        dt = self._sys_dt
        if dt is None:
            return
        ts = ctx.sample_time
        if ts.is_discrete and ts.exact_period != seconds_to_fraction(dt):
            raise fail(self, f"the python-control system has dt={dt} s but the block runs at {ts}")

    def check(self, ctx: CheckContext) -> Checked:
        if self._invalid is not None:
            raise fail(self, self._invalid)
        check_modes(self.path, self.rnd, self.ovf)
        self._check_dt(ctx)
        return Checked()

    def _types(self, b: Builder) -> tuple[DataType, DataType, LinearTypes]:
        out = self.dtype or DOUBLE
        st = self.state_type or out
        acc = self.acc_type or st
        return out, st, LinearTypes(self.coef_type, acc, self.rnd, self.ovf)

    def _states(self, b: Builder, st: DataType) -> list[State]:
        return [b.state(f"x{i + 1}", st, float(self.sys.x0[i])) for i in range(self.sys.n)]

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        out, st, lt = self._types(b)
        xs = [b.read(s) for s in self._states(b, st)]
        S = self.sys
        res = {}
        for i, yn in enumerate(self.output_names):
            terms = [(S.C[i, j], xs[j], f"c{i + 1}{j + 1}") for j in range(S.n)]
            terms += [(S.D[i, j], u[un], f"d{i + 1}{j + 1}") for j, un in enumerate(self.input_names)
                      if un in self.direct_feedthrough()]
            res[yn] = linear_row(b, terms, out, lt)
        return res

    def update(self, b: Builder, u: dict[str, Var]) -> None:
        out, st, lt = self._types(b)
        states = self._states(b, st)
        xs = [b.read(s) for s in states]
        S = self.sys
        nxt = []
        for i in range(S.n):
            terms = [(S.A[i, j], xs[j], f"a{i + 1}{j + 1}") for j in range(S.n)]
            terms += [(S.B[i, j], u[un], f"b{i + 1}{j + 1}") for j, un in enumerate(self.input_names)]
            nxt.append(linear_row(b, terms, st, lt))
        for s, v in zip(states, nxt):
            b.update(s, v)


class DiscreteStateSpace(_DiscreteLinear):
    """``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]``, ``x[0] = x0``.

    ``A`` may be a discrete ``control.StateSpace`` (then ``B``, ``C``, ``D`` are omitted); its
    ``dt`` becomes the sample time unless ``sample_time`` is given (which must then agree), and
    ``dt=True`` means inherited. A continuous system is refused.

    Ports: ``u`` (one input) or ``u1 .. um``; ``y`` (one output) or ``y1 .. yp``. Input ``uj``
    feeds the outputs directly only if column ``j`` of ``D`` is nonzero. Empty ``A`` (``[]``) is
    a pure gain ``y = D u`` without states.

    Each row is computed as the sum, left to right, of the products with the nonzero entries (in
    the order ``x1 .. xn`` then ``u1 .. um``); exact zero entries emit no operation. All outputs
    are computed from ``x[k]`` first; the state update follows in the update phase.

    Types: double by default. ``dtype`` sets the output type, ``state_type`` the state type
    (default ``dtype``, else double), ``acc_type`` the type every product is converted to and
    the sums are formed in (default the state type), ``coef_type`` the type of the matrix entries
    (default: each entry in its own 16-bit type of best precision, quantized to nearest; double
    when the accumulator is floating). Each row is then converted to the state/output type with
    ``rnd``/``ovf``."""

    def __init__(self, A: Any, B: Any = None, C: Any = None, D: Any = 0.0, x0: Any = 0.0, *,
                 dtype: "DataType | str | None" = None, state_type: "DataType | str | None" = None,
                 coef_type: "DataType | str | None" = None, acc_type: "DataType | str | None" = None,
                 rnd: str = "floor", ovf: str = "saturate", name: str | None = None, sample_time: SampleTimeLike = None):
        self._sys_dt: float | None = None
        pending: list[str] = []
        if control_system(A) is not None:
            try:
                sys, self._sys_dt = self._control_system(A, "ss", "DiscreteTransferFunction")
                sample_time = self._sample_time_of(self._sys_dt, sample_time)
                A, B, C, D = sys.A, sys.B, sys.C, sys.D
            except ParameterError as e:
                pending.append(str(e))
        super().__init__(name, sample_time)
        self._setup_types(dtype, state_type, coef_type, acc_type, rnd, ovf)

        def build() -> LinearSystem:
            if pending:
                raise ParameterError(pending[0])
            if (B is None or C is None) and np.asarray(A, dtype=object).size:
                raise ParameterError("needs the matrices A, B, C (and D), or a control.StateSpace")
            return make_ss(A, B, C, D, x0, "")

        self._setup_ports(build)


class DiscreteTransferFunction(_DiscreteLinear):
    """A SISO discrete transfer function ``H = num/den``, realized in controllable canonical form.

    ``variable="z"`` (default): ``num``, ``den`` in descending powers of ``z``, as python-control
    and Simulink's Discrete Transfer Fcn write them. ``variable="z^-1"``: ascending powers of
    ``z^-1`` (``b0 + b1 z^-1 + ...``), as Simulink's Discrete Filter writes them. ``num`` may
    instead be a discrete SISO ``control.TransferFunction`` (``den`` omitted); its ``dt`` becomes
    the sample time unless ``sample_time`` is given (which must then agree).

    Realization: ``den`` is made monic, ``num`` padded to its length (``H`` must be proper), and
    with ``den = [1, a1..an]``, ``num = [b0, b1..bn]``::

        x1[k+1] = -a1 x1[k] - ... - an xn[k] + u[k]
        xi[k+1] = x(i-1)[k]                              (i = 2..n)
        y[k]    = (b1 - a1 b0) x1[k] + ... + (bn - an b0) xn[k] + b0 u[k]

    (the form of ``scipy.signal.tf2ss``), zero initial state, direct feedthrough iff ``b0 != 0``.
    Ports ``u`` and ``y``. Types and rounding as :class:`DiscreteStateSpace` (double by default)."""

    def __init__(self, num: Any, den: Any = None, variable: str = "z", *,
                 dtype: "DataType | str | None" = None, state_type: "DataType | str | None" = None,
                 coef_type: "DataType | str | None" = None, acc_type: "DataType | str | None" = None,
                 rnd: str = "floor", ovf: str = "saturate", name: str | None = None, sample_time: SampleTimeLike = None):
        self._sys_dt = None
        pending: list[str] = []
        if control_system(num) is not None:
            try:
                sys, self._sys_dt = self._control_system(num, "tf", "DiscreteStateSpace")
                sample_time = self._sample_time_of(self._sys_dt, sample_time)
                num, den = tf_from_control(sys, "")
                variable = "z"
            except ParameterError as e:
                pending.append(str(e))
        super().__init__(name, sample_time)
        self._setup_types(dtype, state_type, coef_type, acc_type, rnd, ovf)
        self.num = self.den = None

        def build() -> LinearSystem:
            if pending:
                raise ParameterError(pending[0])
            if den is None:
                raise ParameterError("needs a numerator and a denominator, or a control.TransferFunction")
            if variable not in ("z", "z^-1"):
                raise ParameterError(f"variable must be 'z' or 'z^-1', got {variable!r}")
            self.num, self.den = normalize_tf(num, den, "", variable)
            A, B, C, D = tf_to_ss(self.num, self.den)
            return make_ss(A, B, C, D, 0.0, "")

        self._setup_ports(build)


# ===================================================================== PID
class DiscretePID(Block):
    """Discrete parallel PID on the error ``u`` (input port ``u`` is the error ``e``; output ``y``).

    With ``Ts`` the resolved sample period, integrator state ``xi`` and derivative-filter state
    ``xf`` (both start at 0, or ``initial_integrator`` / ``initial_filter``), each step ``k``:

    Output (in this order)::

        P  = kp * e
        I  = xi
        w  = kd * e - xf
        D  = n * w                       # forward-Euler filtered derivative
        v  = (P + I) + D                 # unsaturated
        y  = clamp(v) = min(max(v, lower), upper)

    Update::

        xi[k+1] = xi + ki_ts * e + kb_ts * (y - v)      (anti_windup="back_calculation")
        xi[k+1] = xi + ki_ts * e                        (anti_windup="none")
        xi[k+1] = xi if (v > upper and ki_ts*e > 0) or (v < lower and ki_ts*e < 0)
                     else xi + ki_ts * e               (anti_windup="clamping")
        xf[k+1] = xf + n_ts * w

    i.e. forward Euler for the integrator (``ki Ts / (z - 1)``) and for the derivative filter
    (``D(z) = kd N / (1 + N Ts / (z - 1))``, Simulink's forward-Euler filter form). The
    calibrations (tunable parameters, the calibration struct in C) are ``kp``, ``ki_ts`` = ki*Ts,
    ``kd``, ``n`` = N, ``n_ts`` = N*Ts and ``kb_ts`` = kb*Ts: the products with ``Ts`` are each one
    quantized value. The I path exists iff ``ki != 0`` and the D path (and ``xf``) iff ``kd != 0``:
    that choice is structural, like Simulink's controller form. ``N*Ts`` must lie in ``(0, 2)``
    (otherwise the forward-Euler filter is unstable).

    Fixed point (``dtype``: output type, default the input's type): every product is exact and
    converted to ``acc_type``; ``I`` and ``xf`` are converted to ``acc_type``; the sums
    ``P + I``, ``+ D``, ``w`` and ``y - v`` are formed in ``acc_type``; the clamp is done in
    ``acc_type`` (limits quantized to it, nearest) and the result converted to ``dtype``;
    ``xi + ...`` is converted to ``state_type`` and ``xf + ...`` to ``filter_type``. All
    conversions use ``rnd``/``ovf``. Defaults: ``acc_type`` is a signed 32-bit type with two more
    integer bits than ``dtype`` (``sfix16_En8`` -> ``sfix32_En22``); ``state_type`` and
    ``filter_type`` default to ``acc_type``; floating ``dtype``: everything in that type. The
    calibrations get ``param_types[name]`` if given, else (inside components) the 16-bit type of
    best precision for their value. The back-calculation uses the clamped sum in ``acc_type``,
    not ``y`` after its conversion to ``dtype``; the limits must be representable in ``dtype``.
    """

    def __init__(self, kp: float = 1.0, ki: float = 0.0, kd: float = 0.0, n: float = 100.0, *,
                 lower: float | None = None, upper: float | None = None,
                 anti_windup: str = "none", kb: float = 0.0,
                 initial_integrator: float = 0.0, initial_filter: float = 0.0,
                 dtype: "DataType | str | None" = None, acc_type: "DataType | str | None" = None,
                 state_type: "DataType | str | None" = None, filter_type: "DataType | str | None" = None,
                 param_types: "dict[str, DataType | str] | None" = None,
                 rnd: str = "floor", ovf: str = "saturate", name: str | None = None, sample_time: SampleTimeLike = None):
        super().__init__(name, sample_time)
        self.kp, self.ki, self.kd, self.n = kp, ki, kd, n
        self.lower, self.upper = lower, upper
        self.anti_windup, self.kb = anti_windup, kb
        self.initial_integrator, self.initial_filter = initial_integrator, initial_filter
        self.dtype = block_type(self.path, "dtype", dtype)
        self.acc_type = block_type(self.path, "acc_type", acc_type)
        self.state_type = block_type(self.path, "state_type", state_type)
        self.filter_type = block_type(self.path, "filter_type", filter_type)
        self.param_types = {k: block_type(self.path, f"param_types[{k!r}]", v) for k, v in (param_types or {}).items()}
        self.rnd, self.ovf = rnd, ovf
        self.inputs = [Port("u")]
        self.outputs = [Port("y", self.dtype)]

    CALIBRATIONS = ("kp", "ki_ts", "kd", "n", "n_ts", "kb_ts")

    @property
    def has_i(self) -> bool:
        return float(self.ki) != 0.0

    @property
    def has_d(self) -> bool:
        return float(self.kd) != 0.0

    @property
    def _limited(self) -> bool:
        return self.lower is not None or self.upper is not None

    @property
    def _back_calculation(self) -> bool:
        return self.anti_windup == "back_calculation" and self._limited

    def check(self, ctx: CheckContext) -> Checked:
        check_modes(self.path, self.rnd, self.ovf)
        v: dict[str, Any] = {k: real_number(self, k, getattr(self, k))
                             for k in ("kp", "ki", "kd", "n", "kb", "initial_integrator", "initial_filter")}
        v["lower"] = opt_real_number(self, "lower", self.lower)
        v["upper"] = opt_real_number(self, "upper", self.upper)
        _check_limits(self, v["lower"], v["upper"])
        if self.anti_windup not in ("none", "back_calculation", "clamping"):
            raise fail(self, f"anti_windup must be 'none', 'back_calculation' or 'clamping', got {self.anti_windup!r}")
        if v["kb"] < 0:
            raise fail(self, f"the back-calculation gain kb must be >= 0, got {v['kb']!r}")
        if self.anti_windup == "back_calculation" and v["kb"] == 0:
            raise fail(self, "anti_windup='back_calculation' needs a back-calculation gain kb > 0")
        unknown = set(self.param_types) - set(self.CALIBRATIONS)
        if unknown:
            raise fail(self, f"param_types names unknown calibrations {sorted(unknown)}; "
                        f"the calibrations are {', '.join(self.CALIBRATIONS)}")
        ts = v["ts"] = _declared_period(self, ctx)
        if self.has_d and not 0 < v["n"] * ts < 2:
            raise fail(self, f"the derivative filter needs 0 < N*Ts < 2 for a stable forward-Euler filter, "
                        f"got N*Ts = {v['n'] * ts!r}")
        values = {"kp": v["kp"]}
        if self.has_i:
            values["ki_ts"] = v["ki"] * ts
            if self._back_calculation:
                values["kb_ts"] = v["kb"] * ts
        if self.has_d:
            values.update(kd=v["kd"], n=v["n"], n_ts=v["n"] * ts)
        desc = {"kp": "proportional gain", "ki_ts": "integral gain times sample period, ki*Ts",
                "kd": "derivative gain", "n": "derivative filter coefficient N [1/s]",
                "n_ts": "derivative filter coefficient times sample period, N*Ts",
                "kb_ts": "back-calculation gain times sample period, kb*Ts"}
        cals: dict[str, Calibration] = {}
        for k, value in values.items():
            pt = self.param_types.get(k)
            if pt is not None:
                representable(self.path, f"calibration {k}", value, pt)
            cals[k] = make_calibration(k, value, pt, description=desc[k])
        return Checked(v, cals)

    def _types(self, b: Builder) -> tuple[DataType, DataType, DataType, DataType]:
        out = b.declared_out_type("y")
        if out.is_bool:
            raise fail(self, "the output type cannot be boolean")
        acc = self.acc_type or _derived_acc_type(out)
        return out, acc, self.state_type or acc, self.filter_type or acc

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        _lowering_period(b, self, b.structural("ts"))
        lower, upper = b.structural("lower"), b.structural("upper")
        out, acc, st, ft = self._types(b)
        for what, limit in (("lower", lower), ("upper", upper)):
            if limit is not None:
                representable(self.path, what, limit, out)
        r, o = self.rnd, self.ovf
        e = u["u"]
        v = b.mul(b.param("kp"), e, acc, r, o, hint="p")
        if self.has_i:
            xi = b.read(b.state("xi", st, b.structural("initial_integrator")))
            v = b.add(v, b.convert(xi, acc, r, o), acc, r, o, hint="pi")
        w = None
        if self.has_d:
            xf = b.read(b.state("xf", ft, b.structural("initial_filter")))
            w = b.sub(b.mul(b.param("kd"), e, acc, r, o), b.convert(xf, acc, r, o), acc, r, o, hint="w")
            v = b.add(v, b.mul(b.param("n"), w, acc, r, o, hint="d"), acc, r, o, hint="v")
        vs = _clamp(b, v, lower, upper, b.t(acc), r)
        b.keep({"v": v, "vs": vs, "w": w})
        return {"y": b.convert(vs, out, r, o)}

    def update(self, b: Builder, u: dict[str, Var]) -> None:
        out, acc, st, ft = self._types(b)
        r, o = self.rnd, self.ovf
        e = u["u"]
        low = b.kept()
        lower, upper = b.structural("lower"), b.structural("upper")
        if self.has_i:
            s = b.state("xi", st, b.structural("initial_integrator"))
            xi = b.read(s)
            inc = b.mul(b.param("ki_ts"), e, acc, r, o, hint="ki_e")
            if self._back_calculation:
                diff = b.sub(low["vs"], low["v"], acc, r, o, hint="sat_minus_unsat")
                inc = b.add(inc, b.mul(b.param("kb_ts"), diff, acc, r, o), acc, r, o, hint="inc")
            new = b.add(xi, inc, st, r, o)
            if self.anti_windup == "clamping" and self._limited:
                zero = b.const(0.0, acc)
                conds = []
                if upper is not None:
                    hi = b.const(upper, acc, "upper")
                    conds.append(b.and_(b.cmp(">", low["v"], hi), b.cmp(">", inc, zero)))
                if lower is not None:
                    lo = b.const(lower, acc, "lower")
                    conds.append(b.and_(b.cmp("<", low["v"], lo), b.cmp("<", inc, zero)))
                stop = conds[0] if len(conds) == 1 else b.or_(conds[0], conds[1])
                new = b.select(stop, xi, new)
            b.update(s, new)
        if self.has_d:
            s = b.state("xf", ft, b.structural("initial_filter"))
            xf = b.read(s)
            b.update(s, b.add(xf, b.mul(b.param("n_ts"), low["w"], acc, r, o), ft, r, o))


# ===================================================================== sample and hold
class ZeroOrderHold(Block):
    """``y = u`` sampled at the block's sample hits and held between them (Simulink's Zero-Order
    Hold): at each hit ``t_j`` the output becomes the input's value at ``t_j`` (for a continuous
    input, the plant output of that tick, before integration over the tick). No state; direct
    feedthrough. The output has the input's type.

    Use it to sample a continuous (or constant) signal at a discrete rate; between two discrete
    rates use :class:`RateTransition`. With an inherited sample time outside a component it takes
    its input's rate, and then it is a plain pass-through."""

    def __init__(self, sample_time: SampleTimeLike = None, name: str | None = None):
        super().__init__(name, sample_time)
        self.inputs = [Port("u")]
        self.outputs = [Port("y")]

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        return {"y": b.copy(u["u"])}


class RateTransition(Block):
    """Moves a signal between two discrete rates; the block runs at its own ``sample_time``
    (inherited: the enclosing component's rate).

    * **fast to slow** (the input's period divides the block's): sample and hold. At each hit of
      the (slow) block the output is the input's current value, i.e. the fast block's output of
      that same tick (the fast output is computed first: the rate transition has direct
      feedthrough). Outputs hold between slow hits.
    * **slow to fast**, ``delay=False`` (default): hold. At each fast hit the output is the value
      the slow rate last computed: at a tick where both rates hit, the fast side runs first (as the
      faster task does on the ECU under rate-monotonic scheduling) and still sees the slow output
      of the previous slow hit; from the next fast hit on, the new one. The compiler does not order
      the slow driver before this block, which is what gives MIL the ECU's timing.
    * **slow to fast**, ``delay=True``: hold with a one-slow-period delay, for deterministic
      transfer between tasks (a slow task can then take its whole period). For ``t`` in
      ``[t_j, t_(j+1))`` between slow hits ``t_j`` the output is the input's value of the slow hit
      ``t_(j-1)``, and ``initial`` during the first slow period. Implemented at the fast rate with
      ``R = Ts_in/Ts`` (an integer) and a counter ``c`` (``c[0] = 0``)::

          y[k]   = h[k]                        (no direct feedthrough)
          h[k+1] = u[k] if c[k] == R - 1 else h[k],   h[0] = initial
          c[k+1] = 0 if c[k] == R - 1 else c[k] + 1

      so the slow value is captured at the last fast step before the next slow hit. It needs the
      input's rate to be known from the declarations (an explicit sample time or a component) and
      the same offset as the block.

    No conversion: the output (and ``h``) has the input's type; ``initial`` is quantized to it.
    ``rate_transition = True`` tells the compiler that a rate change through this block is
    intended."""

    rate_transition = True

    def __init__(self, sample_time: SampleTimeLike = None, delay: bool = False, initial: float = 0.0,
                 name: str | None = None):
        super().__init__(name, sample_time)
        self.delay = bool(delay)
        self.initial = initial
        self.inputs = [Port("u")]
        self.outputs = [Port("y")]
        self.feedthrough = set() if self.delay else {"u"}

    def check(self, ctx: CheckContext) -> Checked:
        initial = real_number(self, "initial", self.initial)
        own = ctx.sample_time
        if not own.is_discrete or (self.sample_time.kind == "inherited" and not ctx.in_component):
            raise fail(self, "a RateTransition needs a discrete sample time: give it sample_time=<period> "
                        "(or place it inside a Component)")
        if not self.delay:
            return Checked({"initial": initial, "ratio": None})
        src = ctx.input_sample_times.get("u")
        if src is None or not src.is_discrete:
            raise fail(self, "delay=True needs the input's discrete rate to be known from the declarations "
                        "(an explicit sample time or a component)")
        ratio = src.exact_period / own.exact_period  # exact: SampleTime holds fractions
        if ratio.denominator != 1:
            raise fail(self, f"delay=True is for slow-to-fast transitions: the input period {src.period} s "
                        f"must be an integer multiple of the block's {own.period} s")
        if src.exact_offset != own.exact_offset:
            raise fail(self, f"delay=True needs the input and the block to have the same offset "
                        f"({src.offset} s vs {own.offset} s)")
        #: R = Ts_in / Ts, the number of fast steps per slow one (docstring)
        return Checked({"initial": initial, "ratio": int(ratio)})

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        if not self.delay:
            return {"y": b.copy(u["u"])}
        return {"y": b.read(b.state("h", b.out_type("y"), b.structural("initial")))}

    def update(self, b: Builder, u: dict[str, Var]) -> None:
        if not self.delay:
            return
        ratio: int = b.structural("ratio")
        h = b.state("h", b.out_type("y"), b.structural("initial"))
        if ratio == 1:
            b.update(h, u["u"])
            return
        c = b.state("c", INT32, 0)
        cv = b.read(c)
        last = b.cmp("==", cv, b.const(ratio - 1, INT32))
        b.update(h, b.select(last, b.convert(u["u"], h.type), b.read(h)))
        b.update(c, b.select(last, b.const(0, INT32), b.add(cv, b.const(1, INT32), INT32)))
