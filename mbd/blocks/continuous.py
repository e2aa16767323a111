"""Continuous blocks, for plants: integrator, transfer function, state space, transport delay.

They always compute in double (inputs of other types are converted to double first) and are not
allowed inside components. Their states are integrated by the simulator's solver
(``docs/simulation.md``): fixed-step RK4 by default, or scipy's ``solve_ivp``; the outputs are
re-evaluated at every solver stage.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from mbd.block import CONTINUOUS, Block, CheckContext, Checked, Port
from mbd.blocks._linear import (LinearSystem, control_system, make_ss, normalize_tf, setup_linear_ports,
                                system_dt, tf_from_control, tf_to_ss)
from mbd.blocks._common import fail, real_number
from mbd.errors import ParameterError
from mbd.types import DOUBLE

if TYPE_CHECKING:
    from mbd.builder import Builder
    from mbd.ir import State, Var

__all__ = ["Integrator", "StateSpace", "TransferFunction", "TransportDelay"]




class Integrator(Block):
    """``y = x``, ``dx/dt = u``, ``x(0) = initial``. No direct feedthrough.

    With ``lower`` and/or ``upper`` limits (a missing one is no bound; ``initial`` must lie within
    them)::

        y     = min(max(x, lower), upper)
        dx/dt = 0   if (x >= upper and u > 0) or (x <= lower and u < 0)
        dx/dt = u   otherwise

    evaluated at every solver stage: the integration stops while the state sits at a limit and
    the input pushes it outward, and resumes as soon as the input changes sign. The solver has no
    reset, so within the step that reaches a limit the state can pass it by at most that step's
    increment (about ``h*|u|``); the output is clamped, and when the input reverses, the output
    leaves the limit once the state is back inside (within about one step)."""

    continuous_states = True

    def __init__(self, initial: float = 0.0, name: str | None = None, unit: str | None = None,
                 lower: float | None = None, upper: float | None = None):
        super().__init__(name, CONTINUOUS)
        self.initial = float(initial)
        self.lower, self.upper = lower, upper
        self.inputs = [Port("u")]
        self.outputs = [Port("y", DOUBLE, unit)]
        self.feedthrough = set()

    def check(self, ctx: CheckContext) -> Checked:
        initial = real_number(self, "initial", self.initial)
        lower = None if self.lower is None else real_number(self, "lower", self.lower)
        upper = None if self.upper is None else real_number(self, "upper", self.upper)
        if lower is not None and upper is not None and not lower < upper:
            raise fail(self, f"needs lower < upper, got lower={lower!r}, upper={upper!r}")
        if (lower is not None and initial < lower) or (upper is not None and initial > upper):
            raise fail(self, f"initial = {initial!r} lies outside the limits [{lower}, {upper}]")
        return Checked({"initial": initial, "lower": lower, "upper": upper})

    def _state(self, b: Builder) -> State:
        return b.state("x", DOUBLE, b.structural("initial"), kind="continuous")

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        lower, upper = b.structural("lower"), b.structural("upper")
        x = b.read(self._state(b))
        if lower is not None:
            x = b.max(x, b.const(lower, DOUBLE, "lower"), DOUBLE)
        if upper is not None:
            x = b.min(x, b.const(upper, DOUBLE, "upper"), DOUBLE)
        return {"y": x}

    def derivatives(self, b: Builder, u: dict[str, Var]) -> None:
        lower, upper = b.structural("lower"), b.structural("upper")
        s = self._state(b)
        du = b.convert(u["u"], DOUBLE)
        if lower is None and upper is None:
            b.derivative(s, du)
            return
        x = b.read(s)
        zero = b.const(0.0, DOUBLE)
        stop = []
        if upper is not None:
            stop.append(b.and_(b.cmp(">=", x, b.const(upper, DOUBLE, "upper")), b.cmp(">", du, zero)))
        if lower is not None:
            stop.append(b.and_(b.cmp("<=", x, b.const(lower, DOUBLE, "lower")), b.cmp("<", du, zero)))
        cond = stop[0] if len(stop) == 1 else b.or_(stop[0], stop[1])
        b.derivative(s, b.select(cond, zero, du))


class _ContinuousLinear(Block):
    """Shared lowering of ``dx/dt = A x + B u``, ``y = C x + D u`` in double.

    Malformed parameters are reported by :meth:`check` (when the block's path is known); until
    then the block has the ports ``u`` and ``y``."""

    continuous_states = True

    sys: LinearSystem
    input_names: list[str]
    output_names: list[str]
    _invalid: str | None

    def _setup(self, build: Callable[[], LinearSystem], unit: str | None) -> None:
        setup_linear_ports(self, build, DOUBLE, unit)

    def check(self, ctx: CheckContext) -> Checked:
        if self._invalid is not None:
            raise fail(self, self._invalid)
        return Checked()

    @staticmethod
    def _control_system(sys: Any, kind: str, block: str) -> Any:
        cs = control_system(sys)
        assert cs is not None
        if cs[0] != kind:
            want, other = ("TransferFunction", "StateSpace") if kind == "tf" else ("StateSpace", "TransferFunction")
            raise ParameterError(f"expected a control.{want} (use the {other} block for a control.{other})")
        dt = system_dt(cs[1])
        if dt != 0:
            raise ParameterError(f"the python-control system is discrete (dt={dt}); use the Discrete{block} "
                                 "block, or give a continuous system (dt=0)")
        return cs[1]

    def _states(self, b: Builder) -> list[State]:
        return [b.state(f"x{i + 1}", DOUBLE, float(self.sys.x0[i]), kind="continuous") for i in range(self.sys.n)]

    @staticmethod
    def _row(b: Builder, terms: list[tuple[float, Var]]) -> Var:
        total = None
        for coef, var in terms:
            if coef == 0.0:
                continue
            prod = var if coef == 1.0 else b.mul(b.const(float(coef), DOUBLE), var, DOUBLE)
            total = prod if total is None else b.add(total, prod, DOUBLE)
        return total if total is not None else b.const(0.0, DOUBLE)

    def output(self, b: Builder, u: dict[str, Var]) -> dict[str, Var]:
        xs = [b.read(s) for s in self._states(b)]
        us = {n: b.convert(v, DOUBLE) for n, v in u.items()}
        S = self.sys
        res = {}
        for i, yn in enumerate(self.output_names):
            terms = [(S.C[i, j], xs[j]) for j in range(S.n)]
            terms += [(S.D[i, j], us[n]) for j, n in enumerate(self.input_names) if n in self.direct_feedthrough()]
            res[yn] = self._row(b, terms)
        return res

    def derivatives(self, b: Builder, u: dict[str, Var]) -> None:
        states = self._states(b)
        xs = [b.read(s) for s in states]
        us = [b.convert(u[n], DOUBLE) for n in self.input_names]
        S = self.sys
        for i, s in enumerate(states):
            terms = [(S.A[i, j], xs[j]) for j in range(S.n)] + [(S.B[i, j], us[j]) for j in range(S.m)]
            b.derivative(s, self._row(b, terms))


class StateSpace(_ContinuousLinear):
    """``dx/dt = A x + B u``, ``y = C x + D u``, ``x(0) = x0`` (double).

    ``A`` may be a continuous ``control.StateSpace`` (then ``B``, ``C``, ``D`` are omitted); a
    discrete one (``dt != 0``) is refused. One continuous state per row of ``A``. Ports: ``u``
    (one input) or ``u1 .. um``; ``y`` (one output) or ``y1 .. yp``; input ``uj`` feeds the
    outputs directly only if column ``j`` of ``D`` is nonzero. Every row is the left-to-right sum
    of the products with the nonzero entries (``x1 .. xn``, then ``u1 .. um``)."""

    def __init__(self, A: Any, B: Any = None, C: Any = None, D: Any = 0.0, x0: Any = 0.0, *,
                 name: str | None = None, unit: str | None = None):
        super().__init__(name, CONTINUOUS)

        def build() -> LinearSystem:
            a, bm, c, d = A, B, C, D
            if control_system(a) is not None:
                sys = self._control_system(a, "ss", "StateSpace")
                a, bm, c, d = sys.A, sys.B, sys.C, sys.D
            elif (bm is None or c is None) and np.asarray(a, dtype=object).size:
                raise ParameterError("needs the matrices A, B, C (and D), or a control.StateSpace")
            return make_ss(a, bm, c, d, x0, "")

        self._setup(build, unit)


class TransferFunction(_ContinuousLinear):
    """A SISO continuous transfer function ``num(s)/den(s)`` (descending powers of ``s``), or a
    continuous SISO ``control.TransferFunction`` as ``num`` (a discrete one is refused).

    Realized in controllable canonical form (the form of ``scipy.signal.tf2ss``): with ``den``
    made monic, ``[1, a1..an]``, and ``num`` padded to ``[b0, b1..bn]`` (``H`` must be proper)::

        dx1/dt = -a1 x1 - ... - an xn + u,   dxi/dt = x(i-1)   (i = 2..n)
        y      = (b1 - a1 b0) x1 + ... + (bn - an b0) xn + b0 u

    one continuous state per order, zero initial state, direct feedthrough iff ``b0 != 0``.
    Ports ``u`` and ``y``."""

    def __init__(self, num: Any, den: Any = None, *, name: str | None = None, unit: str | None = None):
        super().__init__(name, CONTINUOUS)
        self.num = self.den = None

        def build() -> LinearSystem:
            n, d = num, den
            if control_system(n) is not None:
                n, d = tf_from_control(self._control_system(n, "tf", "TransferFunction"), "")
            elif d is None:
                raise ParameterError("needs a numerator and a denominator, or a control.TransferFunction")
            self.num, self.den = normalize_tf(n, d, "", "s")
            A, B, C, D = tf_to_ss(self.num, self.den)
            return make_ss(A, B, C, D, 0.0, "")

        self._setup(build, unit)


class TransportDelay(_ContinuousLinear):
    """A transport delay ``e^(-s*delay)`` **approximated** by the ``order``-th order Padé
    approximant (``control.pade(delay, order)``, numerator and denominator of degree ``order``),
    realized as a state space of ``order`` continuous states. Ports ``u`` and ``y``.

    This is *not* a buffer: it is a rational all-pass filter. Its gain is exactly 1 at every
    frequency and its phase matches ``-omega*delay`` closely at low frequency (the Taylor series
    of ``e^(-s*delay)`` is matched to order ``2*order``); for ``order=5`` the phase error is
    below 1 degree up to ``omega*delay = 6``, then grows quickly (about 9 degrees at 8, 37 at 10).
    A step response is not a delayed step: it jumps to ``(-1)**order`` at once and rings around
    the delayed step (the errors are largest near ``t = delay``). It has direct feedthrough (the
    approximant has ``D = (-1)**order``), so a loop through it still needs another dynamic block.
    ``delay = 0`` is the identity (no state). Its poles have magnitude of order ``order/delay``:
    a short delay makes a stiff plant, so choose the solver step accordingly.

    Realization: the controllable canonical form of the Padé transfer function, then a diagonal
    similarity transform by powers of two (``scipy.linalg.matrix_balance`` of ``A``, so exact)
    because the companion coefficients of a Padé denominator span many orders of magnitude."""

    def __init__(self, delay: float, order: int = 5, *, name: str | None = None, unit: str | None = None):
        super().__init__(name, CONTINUOUS)
        self.delay, self.order = delay, order

        def build() -> LinearSystem:
            try:
                dl = float(delay)
            except (TypeError, ValueError):
                raise ParameterError(f"delay must be a real number, got {delay!r}") from None
            if not (math.isfinite(dl) and dl >= 0):
                raise ParameterError(f"delay must be finite and >= 0, got {delay!r}")
            if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 1 <= order <= 20:
                raise ParameterError(f"order must be an integer in 1..20, got {order!r}")
            self.delay, self.order = dl, int(order)
            if dl == 0:
                return make_ss([], None, None, [[1.0]], 0.0, "")
            import control
            from scipy.linalg import matrix_balance
            pnum, pden = control.pade(dl, self.order)
            n, d = normalize_tf(pnum, pden, "", "s")
            A, B, C, D = tf_to_ss(n, d)
            _, (scale, _perm) = matrix_balance(A, permute=False, separate=True)
            # x = T z with T = diag(scale): A' = T^-1 A T, B' = T^-1 B, C' = C T (powers of 2: exact)
            A = A * scale[np.newaxis, :] / scale[:, np.newaxis]
            return make_ss(A, B / scale[:, np.newaxis], C * scale[np.newaxis, :], D, 0.0, "")

        self._setup(build, unit)
