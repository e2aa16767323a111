"""``mbd sim --mode fixed`` prints one line per fixed-point diagnostic after the run: the inport
of a component fed 1000 in sfix16_En12 saturates at every hit of the 10 ms component."""
import textwrap

import pytest

from vmodel.cli import main

MODEL = textwrap.dedent('''
    from mbd.blocks import Constant, Gain
    from mbd.diagram import Component, Diagram
    from mbd.scenario import Scenario

    def build():
        d = Diagram("m")
        c = d.add(Component("c", 0.01), "c")
        g = c.add(Gain(0.1, param_type="ufix8_En4", dtype="sfix16_En12"), "g")
        c.connect(c.inport("u", "sfix16_En12"), g)
        c.connect(g, c.outport("y", "sfix16_En12"))
        d.connect(d.add(Constant(1000.0), "k"), c.inp.u, name="u")
        d.name_signal(c.out.y, "y")
        d.log("u", "y")
        return d

    SCENARIOS = {"big": Scenario("big", "1000 into sfix16_En12", 1.0, build)}
''')


@pytest.fixture
def model_module(tmp_path, monkeypatch):
    (tmp_path / "diag_model_cli.py").write_text(MODEL)
    monkeypatch.syspath_prepend(str(tmp_path))
    return "diag_model_cli"


def test_sim_prints_each_diagnostic(model_module, tmp_path, capsys):
    assert main(["sim", model_module, "--mode", "fixed", "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err.splitlines()
    lines = [ln for ln in err if ln.startswith("warning: big: ")]
    # 0.1 s ... 1.0 s: 101 hits of the 10 ms component, each saturating 1000 to 8 - 2**-12
    assert "warning: big: saturation: m/c/u [inport u]: saturated 101 times in sfix16_En12, first at t = 0 s; " \
           "worst unsaturated value 1000" in lines
    # 0.1 in ufix8_En4 is 0.125: relative error 0.25
    assert any("precision_loss: m/c/g" in ln and "0.125" in ln and "relative error 0.25" in ln for ln in lines)
    assert len(lines) == 2
    assert not [ln for ln in err if ln.startswith("note: m/c/g")]     # printed once, as a diagnostic
