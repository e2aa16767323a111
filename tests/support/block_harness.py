"""The harness the block tests share: a block fed by source blocks, either in the open diagram
(float) or inside a component with typed inports (fixed point)."""
from __future__ import annotations

from fractions import Fraction

from mbd.blocks import PiecewiseLinear
from mbd.diagram import Component, Diagram
from mbd.simulate import simulate


def run(block, feeds, t_end, mode="float", types=None, period=0.01):
    """Simulate ``feeds`` (port -> source block) -> ``block``; log each input as its port name and
    the output as ``y``. With ``types`` (port -> type name) the block sits in a component whose
    typed inports carry the inputs (converted to nearest, saturated, at the inport)."""
    top = Diagram("m")
    if types is None:
        blk = top.add(block, "blk")
        for port, src in feeds.items():
            s = top.add(src, f"src_{port}")
            top.connect(s, blk.inp[port])
            top.log(s.out.y, name=port)
        top.log(blk.out.y, name="y")
    else:
        c = top.add(Component("c", period), "c")
        blk = c.add(block, "blk")
        for port, src in feeds.items():
            ip = c.inport(port, types[port])
            c.connect(ip, blk.inp[port])
            c.log(ip.out.y, name=port)
            top.connect(top.add(src, f"src_{port}"), c.inp[port])
        c.log(blk.out.y, name="y")
    return simulate(top, t_end, mode=mode)


def sweep(lo, hi, t_end=1.0):
    """A ramp from ``lo`` at 0 to ``hi`` at ``t_end``, held after."""
    return PiecewiseLinear([0.0, t_end], [lo, hi])


def exact(r, name):
    """The logged values of a fixed-point signal as exact Fractions (stored / 2**frac)."""
    t = r.types[name]
    return [Fraction(int(q)) / Fraction(2) ** t.frac for q in r.stored[name]]


def saturating_inport(value: float = 1000.0, dtype: str = "sfix16_En12", period: float = 0.01) -> Diagram:
    """A component ``m/c`` whose inport ``u`` (``dtype``) is fed the constant ``value`` and wired
    straight to its outport ``y``; logged ``u`` and ``y``. With the defaults the inport saturates
    at every tick (1000 is outside sfix16_En12's [-8, 8)): a model with exactly one diagnostic."""
    from mbd.blocks import Constant

    d = Diagram("m")
    c = d.add(Component("c", period), "c")
    c.connect(c.inport("u", dtype), c.outport("y", dtype))
    d.connect(d.add(Constant(value), "src"), c.inp.u, name="u")
    d.name_signal(c.out.y, "y")
    d.log("u", "y")
    return d
