"""``codegen.tools``: the registry of system tools, how each is detected, and the install command."""
from __future__ import annotations

import stat
from pathlib import Path

import pytest

from codegen import tools
from codegen.tools import TOOLS, host_compiler, install_command, require_host_compiler, status, tool
from mbd.errors import MbdError, ToolMissingError


def _script(folder: Path, name: str, body: str) -> Path:
    """An executable shell script ``name`` in ``folder`` (a stand-in for a tool; no C is compiled)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text("#!/bin/sh\n" + body)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def _which_in(folder: Path):
    return lambda name: str(folder / name) if (folder / name).is_file() else None


def test_every_tool_names_its_packages_and_what_it_disables():
    names = [t.name for t in TOOLS]
    assert names == ["gcc", "clang", "cppcheck", "arm-none-eabi-gcc", "avr-gcc", "valgrind", "gcovr"]
    for t in TOOLS:
        assert t.packages and t.purpose and t.disables, t.name
    # a cross compiler is its C library too
    assert tool("arm-none-eabi-gcc").packages == ("gcc-arm-none-eabi", "libnewlib-arm-none-eabi")
    assert tool("avr-gcc").packages == ("gcc-avr", "avr-libc")
    with pytest.raises(KeyError, match="known: gcc, clang"):
        tool("tcc")


def test_one_command_installs_what_is_missing():
    assert install_command([tool("gcc")]) == "sudo apt-get install -y gcc"
    assert install_command([tool("arm-none-eabi-gcc"), tool("gcc"), tool("gcovr")]) == \
        "sudo apt-get install -y gcc-arm-none-eabi libnewlib-arm-none-eabi gcc && pip install gcovr"
    assert install_command([]) == ""


def test_a_tool_not_on_path_is_missing(tmp_path):
    st = status("clang", which=_which_in(tmp_path))
    assert not st.present and st.path is None and st.problem == "not found"
    assert st.reason == "needs clang (not found): sudo apt-get install -y clang"


def test_a_cross_compiler_counts_only_with_its_size_and_its_c_library(tmp_path):
    libc = tmp_path / "lib" / "libc.a"
    libc.parent.mkdir()
    libc.write_bytes(b"!<arch>\n")
    bin_ = tmp_path / "bin"
    # gcc answers -print-file-name with the bare name when it has no such file
    _script(bin_, "arm-none-eabi-gcc", 'echo "libc.a"\n')
    st = status("arm-none-eabi-gcc", which=_which_in(bin_))
    assert st.problem == "found, but arm-none-eabi-size is not"
    _script(bin_, "arm-none-eabi-size", "exit 0\n")
    _script(bin_, "arm-none-eabi-nm", "exit 0\n")
    st = status("arm-none-eabi-gcc", which=_which_in(bin_))
    assert st.problem == "found, but without its C library (libc.a)" and not st.present
    # with newlib: the compiler names a file that exists
    _script(bin_, "arm-none-eabi-gcc", f'case "$*" in *-print-file-name=libc.a*) echo "{libc}";; '
            '*--version*) echo "arm-none-eabi-gcc (fake) 1.0";; esac\n')
    st = status("arm-none-eabi-gcc", version=True, which=_which_in(bin_))
    assert st.present and st.path == str(bin_ / "arm-none-eabi-gcc") and st.version == "arm-none-eabi-gcc (fake) 1.0"


def test_the_host_compiler_is_the_one_sil_builds_with(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc") + " -m64")
    st = host_compiler()
    assert not st.present and "no-such-cc" in st.problem and "$CC" in st.problem
    with pytest.raises(ToolMissingError) as e:
        require_host_compiler("mbd verify")
    assert isinstance(e.value, MbdError) and e.value.tool == "gcc"
    assert e.value.install == "sudo apt-get install -y gcc"
    assert str(e.value).startswith("mbd verify: needs gcc (") and str(e.value).endswith(": sudo apt-get install -y gcc")
    cc = _script(tmp_path, "mycc", 'echo "mycc 9.9"\n')
    monkeypatch.setenv("CC", f"{cc} -O2")
    st = host_compiler(version=True)
    assert st.present and st.path == str(cc) and st.version == "mycc 9.9"
    require_host_compiler("mbd sil")       # no error


def test_an_empty_cc_is_missing(monkeypatch):
    monkeypatch.setenv("CC", "  ")
    assert "empty" in host_compiler().problem
    monkeypatch.delenv("CC")
    monkeypatch.setattr(tools.sysconfig, "get_config_var", lambda name: "definitely-not-a-compiler-xyz")
    assert "sysconfig CC" in host_compiler().problem
