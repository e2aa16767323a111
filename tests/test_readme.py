"""The README's tour runs as written, and its claims hold."""
import re
from pathlib import Path

import numpy as np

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
