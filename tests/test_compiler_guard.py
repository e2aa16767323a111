"""tests/conftest.py fails a test that runs a C compiler without the ``sil`` marker, and only such a
test: checked on a small suite run by pytest in a subprocess with the very same conftest."""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

pytest_plugins = ["pytester"]

CONFTEST = Path(__file__).resolve().parent / "conftest.py"

SUITE = '''
import subprocess, sys
import pytest

SOURCE = "int f(int x) { return x + 1; }\\n"

def _compile(tmp_path):
    (tmp_path / "f.c").write_text(SOURCE)
    subprocess.run(["gcc", "-c", str(tmp_path / "f.c"), "-o", str(tmp_path / "f.o")], check=True)

def test_compiles_unmarked(tmp_path):
    _compile(tmp_path)

def test_compiles_in_a_child_process_unmarked(tmp_path):
    # a compiler started by a child Python (as `mbd verify` in a subprocess does) is seen too
    code = f"import subprocess; subprocess.run(['gcc', '-E', '-x', 'c', '-'], input=b'int x;', check=True)"
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)

@pytest.fixture(scope="session")
def built(tmp_path_factory):
    d = tmp_path_factory.mktemp("b")
    _compile(d)
    return d

def test_uses_a_compiling_session_fixture_unmarked(built):
    assert (built / "f.o").exists()

@pytest.mark.sil
def test_compiles_marked(tmp_path):
    _compile(tmp_path)

def test_runs_no_compiler():
    assert shutil_which_gcc()

def test_compiles_through_CC_unmarked(tmp_path):
    # $CC names the compiler by its absolute path, as sil.build honours it
    import os
    (tmp_path / "g.c").write_text(SOURCE)
    subprocess.run([os.environ["CC"], "-c", str(tmp_path / "g.c"), "-o", str(tmp_path / "g.o")], check=True)

def shutil_which_gcc():
    import shutil
    return shutil.which("gcc")
'''


@pytest.mark.sil  # the inner suite really compiles (its shims run the real gcc, through ours)
@pytest.mark.tools("gcc")
def test_a_test_that_compiles_without_the_sil_marker_fails(pytester: pytest.Pytester,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    pytester.makeconftest(CONFTEST.read_text())
    pytester.makeini("[pytest]\nmarkers =\n    sil: compiles C\naddopts = --strict-markers\n")
    pytester.makepyfile(test_inner=SUITE)
    monkeypatch.setenv("CC", shutil.which("gcc"))
    result = pytester.runpytest_subprocess("-p", "no:cacheprovider")
    # the compile in a session fixture fails the setup of the test that asked for it: an error
    result.assert_outcomes(passed=2, failed=3, errors=1)
    text = result.stdout.str()
    for name in ("test_compiles_unmarked", "test_compiles_in_a_child_process_unmarked",
                 "test_uses_a_compiling_session_fixture_unmarked", "test_compiles_through_CC_unmarked"):
        assert f"test_inner.py::{name} ran a C compiler" in text, text
    assert "gcc -c" in text and "gcc -E -x c -" in text
    assert "test_compiles_marked ran a C compiler" not in text
