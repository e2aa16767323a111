"""The command line: listing, simulating, writing CSV/PNG, and clean exit 2 on bad input."""
import csv
import subprocess
import sys
import textwrap

import pytest

from mbd.cli import main

MODEL = textwrap.dedent('''
    from mbd.blocks import Gain, Integrator
    from mbd.diagram import Diagram
    from mbd.scenario import Scenario

    def build(rate=1.0):
        d = Diagram("decay")
        x = d.add(Integrator(1.0, unit="m"), "x")
        g = d.add(Gain(-rate), "g")
        d.connect(x, g)
        d.connect(g, x)
        d.log(x.out.y, name="x")
        return d

    def broken():
        d = Diagram("broken")
        d.add(Gain(1.0), "g")
        return d

    SCENARIOS = {
        "slow": Scenario("slow", "dx/dt = -x", 1.0, build, dt=0.1),
        "broken": Scenario("broken", "an unconnected gain", 1.0, broken),
    }
''')


@pytest.fixture
def model_module(tmp_path, monkeypatch):
    (tmp_path / "sample_model_cli.py").write_text(MODEL)
    monkeypatch.syspath_prepend(str(tmp_path))
    return "sample_model_cli"


def test_list_scenarios(model_module, capsys):
    assert main(["sim", model_module, "--list"]) == 0
    out = capsys.readouterr().out
    assert "slow" in out and "dx/dt = -x" in out and "broken" in out


def test_sim_writes_csv_with_time_column_and_png(model_module, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sim", model_module, "--scenario", "slow", "--out", str(out)]) == 0
    rows = list(csv.reader(open(out / "slow.csv")))
    assert rows[0] == ["time", "x"]
    assert len(rows) == 1 + 11 and float(rows[-1][0]) == 1.0
    h = 0.1  # RK4 amplification per step for dx/dt = -x
    assert float(rows[-1][1]) == pytest.approx((1 - h + h**2 / 2 - h**3 / 6 + h**4 / 24) ** 10, rel=1e-14)
    assert (out / "slow.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv, message", [
    (["sim", "no_such_module_xyz"], "no model module 'no_such_module_xyz'"),
    (["sim", "{m}", "--scenario", "nope"], "has no scenario 'nope'; available: slow, broken"),
    (["sim", "{m}", "--scenario", "broken"], "broken/g: input 'u' is not connected"),
])
def test_bad_input_exits_2_with_one_clear_message(model_module, capsys, tmp_path, argv, message):
    argv = [a.format(m=model_module) for a in argv] + ["--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_console_script_has_help_and_exit_code_2_without_traceback():
    r = subprocess.run([sys.executable, "-m", "mbd.cli", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "sim" in r.stdout
    r = subprocess.run([sys.executable, "-m", "mbd.cli", "sim", "no.such.model"], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "no model module" in r.stderr


@pytest.mark.parametrize("source, message", [
    ("def broken(:\n", "syntax error in model module"),
    ("import no_such_dependency_xyz\n", "failed to import: No module named 'no_such_dependency_xyz'"),
    ("raise RuntimeError('bad model file')\n", "failed to import: RuntimeError: bad model file"),
    ("from mbd.scenario import Scenario\nfrom mbd.blocks import Constant\n"
     "SCENARIOS = {'s': Scenario('s', 'bad value', 1.0, lambda: Constant('x'))}\n",
     "scenario 's' could not be built: ValueError"),
])
def test_errors_in_the_model_file_exit_2_without_traceback(tmp_path, monkeypatch, capsys, source, message):
    (tmp_path / "bad_model_cli.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert main(["sim", "bad_model_cli", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_unwritable_output_folder_exits_2(model_module, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["sim", model_module, "--scenario", "slow", "--out", str(blocker / "sub")]) == 2
    assert "mbd: error:" in capsys.readouterr().err


def test_installed_console_script():
    import shutil
    exe = shutil.which("mbd")
    assert exe, "pip install -e . puts an mbd command on the PATH"
    r = subprocess.run([exe, "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "sim" in r.stdout
