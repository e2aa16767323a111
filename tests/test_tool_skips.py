"""Without a C compiler the suite skips what needs one, naming the tool and its package, and
fails nothing: a real pytest session in a child whose ``PATH`` has no compiler
(``support.tools.path_without``), on test files that build C in tests and in session fixtures."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from support.tools import path_without

ROOT = Path(__file__).resolve().parents[1]
#: sil tests (cffi builds in fixtures, SIL runs) and tests marked with the tools they need
FILES = ("tests/sil/test_build.py", "tests/codegen/test_inspect.py", "tests/codegen/test_generated.py")


def test_without_gcc_the_compiling_tests_skip_naming_it_and_nothing_fails(tmp_path):
    env = {**os.environ, "PATH": path_without(tmp_path / "bin"), "PYTHONPATH": str(ROOT),
           "MBD_SIL_CACHE": str(tmp_path / "cache")}
    env.pop("CC", None)
    r = subprocess.run([sys.executable, "-m", "pytest", *FILES, "-n", "0", "-p", "no:cacheprovider", "-q", "-rs",
                        "-o", "addopts=--strict-markers -m 'not slow'"],
                       cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    out = r.stdout
    summary = out.strip().splitlines()[-1]
    counts = {k: int(n) for n, k in re.findall(r"(\d+) (passed|skipped|failed|errors?|xfailed)", summary)}
    assert r.returncode == 0, out[-3000:] + r.stderr[-2000:]
    assert "failed" not in counts and "error" not in counts and "errors" not in counts, summary
    assert counts.get("skipped", 0) >= 20, summary
    skips = [line for line in out.splitlines() if line.startswith("SKIPPED")]
    # every skip says which tool and how to install it; the host compiler is gcc's package
    gcc = [s for s in skips if "needs gcc (" in s and "sudo apt-get install -y gcc" in s]
    assert len(gcc) >= 3, "\n".join(skips)
    assert any("test_build.py" in s for s in gcc) and any("test_inspect.py" in s for s in gcc)
    # a test marked with its tool names that tool (cppcheck stays on PATH: only compilers are gone)
    assert all("needs" in s for s in skips), "\n".join(s for s in skips if "needs" not in s)
