"""The README's tour runs as written, and its claims hold."""
import re
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_tour_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) == 3
    monkeypatch.chdir(tmp_path)
    (tmp_path / "build").mkdir()
    ns: dict = {}
    for code in blocks:
        exec(compile(code, "README.md", "exec"), ns)
    fixed, flt = ns["mil_fixed"], ns["mil_float"]
    assert fixed.types["u"].name == "sfix16_En12" and flt.types["u"].name == "double"
    # the PI settles the lag at the set point 1.0 (steady state: y = ref with integral action)
    assert abs(flt["y"][-1] - 1.0) < 0.01 and abs(fixed["y"][-1] - 1.0) < 0.01
    assert (tmp_path / "build" / "demo.png").exists() and (tmp_path / "build" / "demo.csv").exists()
    assert np.isfinite(fixed["y"]).all()


def test_readme_opens_with_the_two_setup_commands():
    first = README.read_text().split("```bash\n", 1)[1].splitlines()[:2]
    assert first[0].startswith("pip install -e . && mbd ")
    assert first[1].startswith('pip install -e ".[test]" && pytest')


CI_RUN = README.parent / ".ci" / "run"


def _section(title: str) -> str:
    text = README.read_text()
    return text.split(f"\n## {title}\n", 1)[1].split("\n## ", 1)[0]


def test_the_prerequisites_follow_the_setup_commands_and_match_ci_and_the_registry():
    from codegen.tools import TOOLS, install_command

    text = README.read_text()
    # right after the two set-up commands
    assert text.index("\n## Prerequisites\n") < text.index("\n## A five-minute tour\n")
    assert text.split("```bash\n", 2)[1].split("```", 1)[0].count("\n") == 2
    prereq = _section("Prerequisites")
    apt = re.findall(r"^sudo apt-get install -y (.+)$", prereq, flags=re.M)
    assert len(apt) == 1, prereq
    readme_packages = apt[0].split()
    assert "mbd doctor" in prereq
    # .ci/run installs the very same list
    (ci,) = re.findall(r'^PACKAGES="([^"]+)"$', CI_RUN.read_text(), flags=re.M)
    assert ci.split() == readme_packages
    # and it is what the registry says installs every system tool (gcovr comes with pip)
    registry = install_command([t for t in TOOLS if t.pip is None])
    assert registry == f"sudo apt-get install -y {' '.join(readme_packages)}"
    for t in TOOLS:
        assert t.name in prereq or t.pip, t.name


@pytest.mark.tools("arm-none-eabi-gcc")
@pytest.mark.sil
def test_the_codegen_example_line_is_what_mbd_codegen_prints(tmp_path, capsys):
    from vmodel.cli import main

    shown = re.search(r"^mbd codegen .*\n# (adas: .*)$", README.read_text(), flags=re.M)
    assert shown, "the README's codegen example"
    assert main(["--project", str(README.parent), "codegen", "--out", str(tmp_path)]) == 0
    (printed,) = [line for line in capsys.readouterr().out.splitlines() if line.startswith("adas: ")]
    assert printed.replace(str(tmp_path / "adas"), "generated_c/adas") == shown.group(1)
