"""Helpers for the linear blocks: normalising transfer functions and state-space matrices, and
lowering ``x' = A x + B u``, ``y = C x + D u`` row by row to step IR.

Nothing here is a block; ``mbd.blocks.discrete`` and ``mbd.blocks.continuous`` build on it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from mbd.block import Port
from mbd.errors import ParameterError
from mbd.types import DataType

__all__: list[str] = []


def _err(name: str, message: str) -> ParameterError:
    """A ParameterError prefixed with ``name`` when there is one (the blocks pass ``""`` while
    they are being constructed and add their full path when they are checked)."""
    return ParameterError(f"{name}: {message}" if name else message)


@dataclass(frozen=True)
class LinearSystem:
    """Real matrices ``A`` (n x n), ``B`` (n x m), ``C`` (p x n), ``D`` (p x m) and ``x0`` (n)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x0: np.ndarray

    @property
    def n(self) -> int:
        return int(self.A.shape[0])

    @property
    def m(self) -> int:
        return int(self.B.shape[1])

    @property
    def p(self) -> int:
        return int(self.C.shape[0])


def _coeffs(what: str, name: str, v: Any) -> np.ndarray:
    try:
        a = np.atleast_1d(np.asarray(v, dtype=float))
    except (TypeError, ValueError):
        raise _err(name, f"{what} must be a sequence of real numbers, got {v!r}") from None
    if a.ndim != 1 or a.size == 0:
        raise _err(name, f"{what} must be a non-empty 1-D sequence of coefficients, got {v!r}")
    if not np.all(np.isfinite(a)):
        raise _err(name, f"{what} has a non-finite coefficient: {list(a)}")
    return a


def normalize_tf(num: Any, den: Any, name: str, variable: str = "z") -> tuple[np.ndarray, np.ndarray]:
    """``(num, den)`` as coefficient arrays in descending powers of ``s``/``z``, ``den`` monic and
    ``num`` left-padded with zeros to ``len(den)``.

    ``variable`` is ``"s"`` or ``"z"`` (descending powers, as python-control and Simulink's
    Transfer Fcn / Discrete Transfer Fcn write them) or ``"z^-1"`` (ascending powers of ``z^-1``,
    as Simulink's Discrete Filter and DSP texts write them: ``b0 + b1 z^-1 + ...``). Raises
    ParameterError for a zero denominator or an improper transfer function."""
    n = _coeffs("numerator", name, num)
    d = _coeffs("denominator", name, den)
    if variable == "z^-1":
        # b0 + b1 z^-1 + ... + bm z^-m = (b0 z^N + ... + bm z^(N-m)) / z^N with N = max(m, n):
        # trailing zero-padding to a common length turns ascending z^-1 into descending z.
        size = max(n.size, d.size)
        n = np.concatenate([n, np.zeros(size - n.size)])
        d = np.concatenate([d, np.zeros(size - d.size)])
        # common trailing zeros are a common factor z^-k: cancel them (they would add dead states)
        while n.size > 1 and n[-1] == 0 and d[-1] == 0:
            n, d = n[:-1], d[:-1]
    elif variable not in ("s", "z"):
        raise _err(name, f"variable must be 's', 'z' or 'z^-1', got {variable!r}")
    nz = np.flatnonzero(d)
    if nz.size == 0:
        raise _err(name, "the denominator is zero")
    d = d[nz[0]:]
    nnz = np.flatnonzero(n)
    n = n[nnz[0]:] if nnz.size else np.zeros(1)
    if n.size > d.size:
        raise _err(name, f"the transfer function is improper (numerator degree {n.size - 1} "
                             f"> denominator degree {d.size - 1}); it cannot be realized")
    lead = d[0]
    d = d / lead
    n = np.concatenate([np.zeros(d.size - n.size), n]) / lead
    return n, d


def tf_to_ss(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The controllable canonical (controller companion) realization of a normalised SISO
    transfer function (``den`` monic, ``num`` of the same length, see :func:`normalize_tf`).

    With ``den = [1, a1, ..., an]`` and ``num = [b0, b1, ..., bn]``::

        A = [[-a1, -a2, ..., -an],      B = [1, 0, ..., 0]^T
             [  1,   0, ...,   0],
             [       ...          ],    C = [b1 - a1 b0, ..., bn - an b0]
             [  0, ...,   1,   0]]      D = b0

    (the same form as ``scipy.signal.tf2ss``)."""
    n = den.size - 1
    b0 = float(num[0])
    A = np.zeros((n, n))
    if n:
        A[0, :] = -den[1:]
        A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    if n:
        B[0, 0] = 1.0
    C = (num[1:] - den[1:] * b0).reshape(1, n)
    D = np.array([[b0]])
    return A, B, C, D


def _matrix(what: str, name: str, v: Any, shape: tuple[int | None, int | None]) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise _err(name, f"{what} must be a real matrix, got {v!r}") from None
    if a.ndim == 0:
        a = a.reshape(1, 1)
    elif a.ndim == 1:
        # a bare vector: a column for B (n x 1), a row for C (1 x n)
        a = a.reshape(-1, 1) if what == "B" else a.reshape(1, -1)
    if a.ndim != 2:
        raise _err(name, f"{what} must be 2-D, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise _err(name, f"{what} has a non-finite entry")
    for i, (want, got) in enumerate(zip(shape, a.shape)):
        if want is not None and got != want:
            raise _err(name, f"{what} has shape {a.shape}, expected "
                                 f"{tuple(s if s is not None else '?' for s in shape)}")
    return a


def make_ss(A: Any, B: Any, C: Any, D: Any, x0: Any, name: str) -> LinearSystem:
    """Validate and shape state-space matrices. Empty ``A`` (``[]``) means no states (a pure gain
    ``y = D u``); ``D`` may be a scalar 0 for any shape; ``x0`` a scalar (every state) or a vector."""
    try:
        A_arr = np.asarray(A, dtype=float)
    except (TypeError, ValueError):
        raise _err(name, f"A must be a real matrix, got {A!r}") from None
    if A_arr.size == 0:
        n = 0
        A_m = np.zeros((0, 0))
    else:
        A_m = _matrix("A", name, A, (None, None))
        n = A_m.shape[0]
        if A_m.shape[1] != n:
            raise _err(name, f"A must be square, got shape {A_m.shape}")
    if n == 0:
        D_m = _matrix("D", name, D, (None, None))
        p, m = D_m.shape
        B_m, C_m = np.zeros((0, m)), np.zeros((p, 0))
    else:
        B_m = _matrix("B", name, B, (n, None))
        C_m = _matrix("C", name, C, (None, n))
        m, p = B_m.shape[1], C_m.shape[0]
        try:
            D_arr = np.asarray(D, dtype=float)
        except (TypeError, ValueError):
            raise _err(name, f"D must be a real matrix, got {D!r}") from None
        if D_arr.ndim == 0 and D_arr == 0:
            D_m = np.zeros((p, m))
        else:
            D_m = _matrix("D", name, D, (p, m))
    if m == 0 or p == 0:
        raise _err(name, "a state-space block needs at least one input and one output")
    try:
        x = np.atleast_1d(np.asarray(x0, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise _err(name, f"x0 must be a real vector, got {x0!r}") from None
    if x.size == 1 and n != 1:
        x = np.full(n, float(x[0]))
    if x.size != n:
        raise _err(name, f"x0 has {x.size} entries but the system has {n} states")
    if not np.all(np.isfinite(x)):
        raise _err(name, "x0 has a non-finite entry")
    return LinearSystem(A_m, B_m, C_m, D_m, x)


def control_system(sys: Any) -> tuple[str, Any] | None:
    """``("tf"|"ss", sys)`` for a python-control TransferFunction / StateSpace, else None."""
    try:
        import control
    except ImportError:  # python-control is a dependency, but the blocks do not need it otherwise
        return None
    if isinstance(sys, control.TransferFunction):
        return "tf", sys
    if isinstance(sys, control.StateSpace):
        return "ss", sys
    return None


def system_dt(sys: Any) -> float | bool:
    """python-control's ``dt``: 0 (continuous), True (discrete, unspecified) or a period."""
    dt = sys.dt
    if dt is None:
        return 0
    if dt is True:
        return True
    return float(dt)


def tf_from_control(sys: Any, name: str) -> tuple[np.ndarray, np.ndarray]:
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise _err(name, f"only SISO transfer functions are supported "
                             f"(got {sys.noutputs}x{sys.ninputs}); use a state-space block for MIMO")
    return np.asarray(sys.num[0][0], dtype=float), np.asarray(sys.den[0][0], dtype=float)


def port_names(prefix: str, count: int) -> list[str]:
    """``[prefix]`` for one port, else ``prefix1 .. prefixN``."""
    return [prefix] if count == 1 else [f"{prefix}{i + 1}" for i in range(count)]


# ===================================================================== lowering
@dataclass(frozen=True)
class LinearTypes:
    """Types used to lower a linear map; each is the *declared* type (the Builder applies the
    data type override). ``coef`` None: each coefficient in its own 16-bit best-precision type."""

    coef: DataType | None
    acc: DataType
    rnd: str
    ovf: str


def coef_const(b: Any, value: float, types: LinearTypes, hint: str) -> Any:
    """A coefficient as a constant: in ``types.coef``, else in the accumulator type if that is
    floating, else in the 16-bit type of best precision; quantized offline to nearest (with the
    Builder's precision-loss diagnostic)."""
    t = types.coef
    if t is None and types.acc.is_float:
        t = types.acc
    return b.parameter(hint, float(value), t)


def linear_row(b: Any, terms: Sequence[tuple[float, Any, str]], out: DataType, types: LinearTypes) -> Any:
    """``sum(coef * var)`` over ``terms`` (``(coef, var, hint)``), exact zeros skipped.

    Each product is converted to the accumulator type, the products are added left to right in
    the accumulator type, and the sum is converted to ``out`` (all with ``types.rnd``/``ovf``)."""
    acc_t = types.acc
    total = None
    for coef, var, hint in terms:
        if coef == 0.0:
            continue
        if coef == 1.0 and acc_t.is_float and var.type == acc_t:
            prod = var
        else:
            prod = b.mul(coef_const(b, coef, types, hint), var, acc_t, types.rnd, types.ovf)
        total = prod if total is None else b.add(total, prod, acc_t, types.rnd, types.ovf)
    if total is None:
        return b.const(0.0, out)
    return b.convert(total, out, types.rnd, types.ovf)


def setup_linear_ports(block: Any, build: Any, out_type: Any, unit: str | None) -> None:
    """Ports and feedthrough of a linear block from ``build()``'s LinearSystem: inputs u1..um (or
    u), outputs y1..yp (or y) of ``out_type``; an input feeds through iff its column of D is
    nonzero. A ParameterError from ``build`` is kept for the block's ``check`` (where the error can
    name the block's full path)."""
    block._invalid = None
    try:
        sysm = build()
    except ParameterError as e:
        block._invalid = str(e)
        sysm = make_ss([], None, None, [[0.0]], 0.0, "")
    block.sys = sysm
    block.input_names = port_names("u", sysm.m)
    block.output_names = port_names("y", sysm.p)
    block.inputs = [Port(n) for n in block.input_names]
    block.outputs = [Port(n, out_type, unit) for n in block.output_names]
    block.feedthrough = {n for j, n in enumerate(block.input_names) if np.any(sysm.D[:, j] != 0)}
