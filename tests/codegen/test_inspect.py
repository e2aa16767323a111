"""``codegen.inspect``: the floating-point check, ROM/RAM on the target's compiler, line counts."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

import codegen.inspect as inspect_mod
import codegen.memory as memory_mod
import codegen.tools as tools_mod
from codegen.inspect import (MemoryUse, component_lines, find_floating_point, interface_probe,
                             measure_component_memory, toolchain_for)
from codegen.package import generate_ecu
from codegen.profiles import CORTEX_M4, ECM16, HOST_TOOLCHAIN, HOST_X86_64, PROFILES, TARGET_TOOLCHAINS
from mbd.blocks import Gain, UnitDelay
from mbd.diagram import Component
from codegen.memory import ecu_toolchain
from mbd.errors import CodegenError, ToolMissingError
from codegen.ecu import ECU
from models.ecus import ECUS

# a sibling test module: pytest's default (prepend) import mode puts this folder on sys.path
from test_generated import kitchen_sink
from support.tools import require

REPO = Path(__file__).resolve().parents[2]
needs_gcc = pytest.mark.tools("gcc")     # with its size and nm (codegen.tools)
CRUISE = ECUS["adas"].components[0]

#: the toolchains as docs/codegen.md states them, written out independently of the table
DOCUMENTED = {
    "cortex_m4": ("arm-none-eabi-gcc", "arm-none-eabi-size", ["-std=c99", "-fno-common", "-mcpu=cortex-m4", "-mthumb", "-Os"]),
    "ecm16": ("avr-gcc", "avr-size", ["-std=c99", "-fno-common", "-mmcu=atmega2560", "-Os"]),
    "ecm16_logical_shift": ("avr-gcc", "avr-size", ["-std=c99", "-fno-common", "-mmcu=atmega2560", "-Os"]),
    "host_x86_64": ("gcc", "size", ["-std=c99", "-fno-common", "-O2"]),
}


def double_component() -> Component:
    c = Component("dbl_ctrl", 0.01)
    u = c.inport("u", "double")
    y = c.outport("y", "double")
    g = c.add(Gain(2.5, dtype="double"), "gain")
    d = c.add(UnitDelay(0.0, dtype="double"), "delay")
    c.connect(u, g)
    c.connect(g, d)
    c.connect(d, y)
    return c


def _generate(tmp_path: Path, profile, *components, name: str = "probe_ecu"):
    return generate_ecu(ECU(name, profile.with_base_rate(0.01), components or (CRUISE,)), tmp_path)


def _need(cc: str, size_tool: str) -> None:
    """Skip without the compiler (the registry's check includes its ``size_tool``)."""
    require(cc)


def _berkeley(size_tool: str, obj: Path) -> tuple[int, int, int]:
    out = subprocess.run([size_tool, str(obj)], capture_output=True, text=True, check=True).stdout
    text, data, bss = (int(v) for v in out.splitlines()[1].split()[:3])
    return text, data, bss


def _compile(cc: str, flags: list[str], c_file: Path, include: Path, obj: Path) -> None:
    r = subprocess.run([cc, *flags, "-I", str(include), "-c", str(c_file), "-o", str(obj)], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr


def _struct_sizes(cc: str, size_tool: str, flags: list[str], folder: Path, comp: str, tmp: Path) -> dict[str, int]:
    """sizeof of each interface struct on that compiler, each in its own section (-fdata-sections),
    read with ``size -A``: independent of the probe the library compiles."""
    src = tmp / "sizes.c"
    src.write_text(f'#include "{comp}.h"\n' + "".join(f"unsigned char sz_{t}[sizeof({comp}_{t}_t)];\n"
                                                     for t in ("state", "in", "out", "cal")))
    obj = tmp / "sizes.o"
    _compile(cc, [*flags, "-fdata-sections"], src, folder, obj)
    out = subprocess.run([size_tool, "-A", str(obj)], capture_output=True, text=True, check=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if parts and parts[0].startswith(".bss.sz_"):
            sizes[parts[0][len(".bss.sz_"):]] = int(parts[1])
    assert set(sizes) == {"state", "in", "out", "cal"}, out
    return sizes


# ===================================================================== the toolchain table
def test_every_shipped_profile_has_its_documented_toolchain():
    assert set(TARGET_TOOLCHAINS) == set(PROFILES) == set(DOCUMENTED)
    for name, (cc, size, flags) in DOCUMENTED.items():
        tc = TARGET_TOOLCHAINS[name]
        assert (tc.cc, tc.size, list(tc.flags)) == (cc, size, flags), name
    assert HOST_TOOLCHAIN.cc == "gcc" and "-DMBD_HOST_BUILD" in HOST_TOOLCHAIN.flags
    # the profile stays as it was: the toolchain is not hashed into manifests
    assert "cc" not in CORTEX_M4.as_dict() and "toolchain" not in CORTEX_M4.as_dict()


# ===================================================================== ROM and RAM
@pytest.mark.parametrize("profile_name", ["cortex_m4", "ecm16", "host_x86_64"])
@pytest.mark.sil
def test_rom_and_ram_match_an_independent_build(tmp_path, profile_name):
    cc, size_tool, flags = DOCUMENTED[profile_name]
    _need(cc, size_tool)
    profile = PROFILES[profile_name]
    gen = _generate(tmp_path / "gen", profile, CRUISE, kitchen_sink)
    for comp in ("cruise_ctrl", "sink"):
        mem = measure_component_memory(gen.path, comp, profile)
        assert isinstance(mem, MemoryUse)
        assert (mem.compiler, list(mem.flags)) == (cc, flags)
        work = tmp_path / f"{comp}_indep"
        work.mkdir()
        obj = work / f"{comp}.o"
        _compile(cc, flags, gen.path / f"{comp}.c", gen.path, obj)
        text, data, bss = _berkeley(size_tool, obj)
        structs = _struct_sizes(cc, size_tool, flags, gen.path, comp, work)
        # the deepest frame, from the compiler's own stack-usage file of an independent build
        subprocess.run([cc, *flags, "-fstack-usage", "-c", str(gen.path / f"{comp}.c"), "-o", str(obj),
                        "-I", str(gen.path)], check=True, capture_output=True)
        deepest = max(int(line.split("\t")[1]) for line in obj.with_suffix(".su").read_text().splitlines())
        assert mem.rom == text + data, comp
        assert mem.stack_bytes == deepest and mem.stack_bytes > 0, comp
        assert mem.ram == data + bss + sum(structs.values()) + deepest, (comp, structs)
        assert mem.interface_bytes == sum(structs.values())
        assert mem.rom > 100 and mem.interface_bytes > 0


@needs_gcc
@pytest.mark.sil
def test_ram_is_the_sizeof_of_the_four_structs_as_a_host_program_prints_them(tmp_path):
    gen = _generate(tmp_path / "gen", HOST_X86_64, CRUISE, kitchen_sink)
    for comp in ("cruise_ctrl", "sink"):
        main = tmp_path / f"{comp}_sizeof.c"
        main.write_text(f'#include <stdio.h>\n#include "{comp}.h"\n'
                        "int main(void)\n{\n"
                        f'    printf("%lu\\n", (unsigned long)(sizeof({comp}_state_t) + sizeof({comp}_in_t) + '
                        f"sizeof({comp}_out_t) + sizeof({comp}_cal_t)));\n"
                        "    return 0;\n}\n")
        exe = tmp_path / f"{comp}_sizeof"
        r = subprocess.run(["gcc", "-std=c99", "-I", str(gen.path), str(main), "-o", str(exe)],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        structs = int(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout)
        mem = measure_component_memory(gen.path, comp, HOST_X86_64)
        assert mem.interface_bytes == structs
        assert mem.ram == mem.object_size.data + mem.object_size.bss + structs + mem.stack_bytes
    # the cruise controller: in {v_ref, v}, out {u} int16_t; state {xi} int32_t; cal 3 x uint16_t
    assert measure_component_memory(gen.path, "cruise_ctrl", HOST_X86_64).interface_bytes == 4 + 2 + 4 + 6


@needs_gcc
@pytest.mark.sil
def test_a_large_local_shows_in_the_stack_frame(tmp_path):
    """An independent expectation: a function with a 400-byte local array needs at least that."""
    from codegen.inspect import stack_frames

    src = tmp_path / "deep.c"
    src.write_text("void touch(volatile unsigned char *p);\n"
                   "void deep(void)\n{\n    volatile unsigned char buf[400];\n    touch(buf);\n}\n"
                   "int shallow(int x)\n{\n    return x + 1;\n}\n")
    frames = dict(stack_frames(src, tmp_path, HOST_TOOLCHAIN))
    assert frames["deep"] >= 400 and frames["shallow"] < 64


@needs_gcc
@pytest.mark.sil
def test_a_helper_that_was_not_inlined_adds_its_frame_to_the_stack(tmp_path):
    """The bound is the deepest entry frame plus the deepest helper frame, each as gcc's own
    stack-usage file reports it for an independent build."""
    (tmp_path / "comp.h").write_text(
        "typedef struct { int x; } comp_state_t;\ntypedef struct { int u; } comp_in_t;\n"
        "typedef struct { int y; } comp_out_t;\ntypedef struct { int k; } comp_cal_t;\n"
        "void comp_step(comp_state_t *s);\n")
    (tmp_path / "comp.c").write_text(
        '#include "comp.h"\nvoid sink(volatile char *p);\n'
        "static __attribute__((noinline)) void helper(void)\n{\n    volatile char b[300];\n    sink(b);\n}\n"
        "void comp_step(comp_state_t *s)\n{\n    volatile char a[100];\n    sink(a);\n    helper();\n"
        "    s->x++;\n}\n")
    mem = measure_component_memory(tmp_path, "comp", HOST_X86_64)
    obj = tmp_path / "indep.o"
    subprocess.run(["gcc", *HOST_TOOLCHAIN.flags, "-fstack-usage", "-c", str(tmp_path / "comp.c"), "-o", str(obj)],
                   check=True, capture_output=True)
    frames = {line.split("\t")[0].rsplit(":", 1)[-1]: int(line.split("\t")[1])
              for line in obj.with_suffix(".su").read_text().splitlines()}
    assert frames["helper"] >= 300 and frames["comp_step"] >= 100
    assert mem.stack_bytes == frames["comp_step"] + frames["helper"]


@needs_gcc
@pytest.mark.sil
def test_without_the_cross_compiler_nothing_else_measures(tmp_path, monkeypatch):
    """No fallback: the host gcc's x86-64 -O2 sizes say nothing about the ECU's flash, so without
    arm-none-eabi-gcc there is no measurement, and the error names the tool and its packages."""
    gen = _generate(tmp_path / "gen", CORTEX_M4)
    real = shutil.which
    monkeypatch.setattr(memory_mod.shutil, "which",
                        lambda name: None if name.startswith(("arm-none-eabi", "avr-")) else real(name))
    monkeypatch.setattr(tools_mod.shutil, "which",
                        lambda name: None if name.startswith(("arm-none-eabi", "avr-")) else real(name))
    assert toolchain_for(CORTEX_M4) is None
    assert measure_component_memory(gen.path, "cruise_ctrl", CORTEX_M4) is None
    with pytest.raises(ToolMissingError) as e:
        ecu_toolchain(CORTEX_M4)
    assert e.value.tool == "arm-none-eabi-gcc"
    assert str(e.value) == ("arm-none-eabi-gcc not found: sudo apt-get install -y gcc-arm-none-eabi "
                            "libnewlib-arm-none-eabi")
    with pytest.raises(ToolMissingError, match="avr-gcc not found: sudo apt-get install -y gcc-avr avr-libc"):
        ecu_toolchain(ECM16)
    # the host profile still measures on its own compiler, the host gcc
    assert ecu_toolchain(HOST_X86_64) == TARGET_TOOLCHAINS["host_x86_64"]


def test_a_profile_without_a_known_compiler_is_not_measured(tmp_path):
    from codegen.profiles import AVR8_NARROW
    with pytest.raises(ToolMissingError, match="no compiler is known for target profile avr8_narrow"):
        ecu_toolchain(AVR8_NARROW)


def test_no_compiler_means_no_measurement(tmp_path, monkeypatch):
    gen = _generate(tmp_path / "gen", CORTEX_M4)
    monkeypatch.setattr(memory_mod.shutil, "which", lambda name: None)
    monkeypatch.setattr(tools_mod.shutil, "which", lambda name: None)
    assert toolchain_for("cortex_m4") is None
    assert measure_component_memory(gen.path, "cruise_ctrl", "cortex_m4") is None
    with pytest.raises(CodegenError, match="no generated component"):
        measure_component_memory(gen.path, "nope", CORTEX_M4)
    with pytest.raises(CodegenError, match="unknown target profile"):
        measure_component_memory(gen.path, "cruise_ctrl", "z80")


def test_the_probe_defines_one_object_of_the_summed_sizes():
    text = interface_probe("cruise_ctrl")
    assert '#include "cruise_ctrl.h"' in text
    assert ("unsigned char mbd_probe_interface[sizeof(cruise_ctrl_state_t) + sizeof(cruise_ctrl_in_t) + "
            "sizeof(cruise_ctrl_out_t) + sizeof(cruise_ctrl_cal_t)];") in text


def test_component_lines_match_the_manifest(tmp_path):
    gen = _generate(tmp_path, CORTEX_M4, CRUISE, kitchen_sink)
    for comp in ("cruise_ctrl", "sink"):
        files = gen.manifest.to_dict()["files"]
        assert component_lines(gen.path, comp) == files[f"{comp}.c"]["lines"] + files[f"{comp}.h"]["lines"]
    assert component_lines(REPO / "generated_c" / "adas", "cruise_ctrl") == sum(
        (REPO / "generated_c" / "adas" / n).read_text().count("\n") for n in ("cruise_ctrl.c", "cruise_ctrl.h"))
    with pytest.raises(CodegenError, match="cannot read"):
        component_lines(gen.path, "nope")


# ===================================================================== floating point
@pytest.mark.tools("gcc")
@pytest.mark.sil
def test_float_check_finds_the_doubles_of_a_double_component_and_none_in_the_fixed_point_ones(tmp_path):
    gen = _generate(tmp_path, HOST_X86_64, CRUISE, kitchen_sink, double_component)
    assert [c.uses_float for c in gen.components] == [False, False, True]
    found = find_floating_point(gen.path / "dbl_ctrl.c", gen.path, HOST_X86_64)
    assert "dbl_ctrl.c:" in " ".join(found) and "dbl_ctrl.h:" in " ".join(found)
    assert any(f.endswith(": literal 2.5") for f in found) and any(f.endswith(": type double") for f in found)
    lines = (gen.path / "dbl_ctrl.c").read_text().splitlines()
    for f in found:
        file, line, what = f.split(":", 2)
        if file == "dbl_ctrl.c":
            text = lines[int(line) - 1]
            assert what.split()[-1] in text, (f, text)
    # the ECU computes in double somewhere, so mbd_target.h and mbd_fixpt.h carry double code:
    # that is not the fixed-point components' floating point
    assert "double" in (gen.path / "mbd_target.h").read_text()
    for comp in ("cruise_ctrl", "sink"):
        assert find_floating_point(gen.path / f"{comp}.c", gen.path, HOST_X86_64) == [], comp
    # and the committed code, on its own profile
    committed = REPO / "generated_c" / "adas"
    assert find_floating_point(committed / "cruise_ctrl.c", committed, ECUS["adas"].profile) == []


@pytest.mark.parametrize("profile, expected", [
    (CORTEX_M4, {"__aeabi_dmul", "__aeabi_dadd", "__aeabi_i2d", "__aeabi_f2iz"}),   # ARM RTABI names
    (ECM16, {"__mulsf3", "__addsf3", "__floatsisf", "__fixsfsi"}),                  # avr-gcc: double is float
])
@pytest.mark.sil
def test_the_object_check_sees_the_soft_float_calls_of_the_target(tmp_path, profile, expected):
    from codegen.inspect import find_float_calls, toolchain_for

    require(TARGET_TOOLCHAINS[profile.name].cc)
    assert toolchain_for(profile) == TARGET_TOOLCHAINS[profile.name]
    src = tmp_path / "f.c"
    src.write_text("double f(double x, int i) { return x * 2.5 + (double)i; }\nint g(float y) { return (int)y; }\n")
    assert set(find_float_calls(src, tmp_path, profile)) == expected
    committed = REPO / "generated_c" / "adas"
    assert find_float_calls(committed / "cruise_ctrl.c", committed, ECUS["adas"].profile) == []


@pytest.mark.sil
def test_float_check_errors(tmp_path, monkeypatch):
    bad = tmp_path / "bad.c"
    bad.write_text("int f( {\n")
    if shutil.which("gcc"):
        with pytest.raises(CodegenError, match="does not parse"):
            find_floating_point(bad, tmp_path, HOST_X86_64)
        missing = tmp_path / "missing.c"
        missing.write_text('#include "not_there.h"\n')
        with pytest.raises(CodegenError, match="gcc -E failed"):
            find_floating_point(missing, tmp_path, HOST_X86_64)
    monkeypatch.setattr(inspect_mod.shutil, "which", lambda name: None)
    with pytest.raises(CodegenError, match="gcc is needed"):
        find_floating_point(bad, tmp_path, "host_x86_64")
