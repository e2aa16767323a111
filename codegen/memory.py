"""ROM and RAM of generated C, measured one way: with the ECU's own compiler.

``mbd codegen`` (its summary line, :func:`codegen.package.summary_line`) and ``mbd verify`` (the
``rom``/``ram`` requirements and the report's code metrics) both take a component's figures from
:func:`measure_component_memory` and print them with :func:`memory_text`, under the same labels:
``cruise_ctrl ROM 218 B RAM 40 B (arm-none-eabi-gcc -Os)``.

The compiler is the toolchain of the ECU's target profile (:data:`codegen.profiles.TARGET_TOOLCHAINS`,
:func:`ecu_toolchain`), and nothing else: there is no fallback to the host gcc, whose sizes
(x86-64, ``-O2``) say nothing about the ECU's flash. When the ECU's compiler (or its ``size``, or
its C library) is missing, :func:`ecu_toolchain` raises :class:`~mbd.errors.ToolMissingError`
naming it and its Debian packages (:mod:`codegen.tools`): ``mbd codegen`` prints ``size: n/a (...)``
and a ``rom``/``ram`` requirement is *inconclusive*.
"""
from __future__ import annotations

import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from codegen.profiles import PROFILES, TARGET_TOOLCHAINS, TargetProfile, Toolchain
from codegen.tools import TOOLS, Tool, ToolStatus, status, tool
from mbd.errors import CodegenError, ToolMissingError

__all__ = ["ObjectSize", "MemoryUse", "measure_size", "measure_component_memory", "ecu_toolchain", "toolchain_for",
           "toolchain_status", "resolve_profile", "unavailable_reason", "toolchain_label", "interface_probe",
           "stack_frames", "memory_text", "unavailable_text"]


# ===================================================================== an object's sections
@dataclass(frozen=True)
class ObjectSize:
    """``size`` of an object file: ROM is text + data (initialized data is stored in flash),
    RAM is data + bss."""

    text: int
    data: int
    bss: int

    @property
    def rom(self) -> int:
        return self.text + self.data

    @property
    def ram(self) -> int:
        return self.data + self.bss


def measure_size(c_file: "str | Path", include_dir: "str | Path | None" = None, cc: str = "gcc",
                 flags: tuple[str, ...] = ("-std=c99", "-O2", "-DMBD_HOST_BUILD"),
                 size: str = "size") -> ObjectSize | None:
    """Compile ``c_file`` with ``cc -c`` and read its sizes with ``size`` (``arm-none-eabi-size``
    for a cross compiler's object, Berkeley format: text includes rodata); None if either tool is
    absent or the file does not build on this compiler (a 16-bit-int profile on a 32-bit host)."""
    compiler, size = shutil.which(cc), shutil.which(size)
    if compiler is None or size is None:
        return None
    c_file = Path(c_file)
    with tempfile.TemporaryDirectory(prefix="mbd-size-") as tmp:
        obj = Path(tmp) / (c_file.stem + ".o")
        cmd = [compiler, *flags, "-c", str(c_file), "-o", str(obj), "-I", str(include_dir or c_file.parent)]
        if subprocess.run(cmd, capture_output=True, text=True).returncode != 0:
            return None
        out = subprocess.run([size, str(obj)], capture_output=True, text=True)
    if out.returncode != 0:
        return None
    lines = out.stdout.strip().splitlines()
    try:
        text, data, bss = (int(v) for v in lines[1].split()[:3])
    except (IndexError, ValueError):
        return None
    return ObjectSize(text, data, bss)



# ===================================================================== ROM and RAM of a component
@dataclass(frozen=True)
class MemoryUse:
    """What a component needs on its ECU (:func:`measure_component_memory`), in bytes.

    ``rom`` is text + data of the component's object (Berkeley ``size``: text includes rodata, so
    the calibration defaults and lookup tables are in it; initialized data is stored in flash).
    ``ram`` is data + bss of the object, plus one instance of each struct the caller allocates for
    it: state, inputs, outputs and calibration (``interface_bytes``, the sum of their ``sizeof``
    on that compiler), plus its stack (``stack_bytes``, from the compiler's ``-fstack-usage``: the
    scheduler enters one ``<component>_...`` function at a time, which may call a runtime helper
    the compiler did not inline, which calls nothing; so the deepest entry frame plus the deepest
    helper frame; 0 when the compiler does not report frames). ``compiler`` and ``flags`` are what was run;
    ``object_size`` the raw sizes."""

    rom: int
    ram: int
    compiler: str
    flags: tuple[str, ...]
    object_size: ObjectSize
    interface_bytes: int
    stack_bytes: int = 0
    #: the frame of each function, bytes (``-fstack-usage``)
    frames: tuple[tuple[str, int], ...] = ()


def resolve_profile(profile: "TargetProfile | str") -> TargetProfile:
    """A profile, or the name of one of :data:`~codegen.profiles.PROFILES`."""
    if isinstance(profile, TargetProfile):
        return profile
    try:
        return PROFILES[profile]
    except KeyError:
        raise CodegenError(f"unknown target profile {profile!r}; known: {', '.join(sorted(PROFILES))}") from None


def toolchain_status(profile: "TargetProfile | str") -> tuple[Toolchain | None, ToolStatus | None]:
    """The profile's own toolchain and, when it cannot be used here, the status of its compiler
    saying why (its ``problem``); ``(None, None)`` for a profile without a toolchain in
    :data:`~codegen.profiles.TARGET_TOOLCHAINS`."""
    tc = TARGET_TOOLCHAINS.get(profile.name if isinstance(profile, TargetProfile) else profile)
    if tc is None:
        return None, None
    if tc.cc in _REGISTERED:
        st = status(tool(tc.cc))        # its size, nm and C library included
        if st.present and shutil.which(tc.size) is None:   # a table entry whose size the registry does not list
            st = ToolStatus(st.tool, st.path, f"found, but {tc.size} is not")
    else:
        problem = next((f"{c} not found" for c in (tc.cc, tc.size) if shutil.which(c) is None), None)
        st = ToolStatus(_unregistered(tc), shutil.which(tc.cc), problem)
    return tc, st


def ecu_toolchain(profile: "TargetProfile | str") -> Toolchain:
    """The toolchain the profile's code is measured with: its own (``TARGET_TOOLCHAINS``), when
    installed with its ``size`` and C library. A :class:`~mbd.errors.ToolMissingError` naming the
    missing tool and how to install it otherwise, or naming the profile when it has no toolchain:
    never another compiler in its place."""
    name = profile.name if isinstance(profile, TargetProfile) else profile
    tc, st = toolchain_status(name)
    if tc is None or st is None:
        raise ToolMissingError(f"no compiler is known for target profile {name} (codegen.profiles.TARGET_TOOLCHAINS "
                               f"lists {', '.join(sorted(TARGET_TOOLCHAINS))})", tool=name, install="")
    if not st.present:
        raise ToolMissingError(unavailable_reason(st), tool=st.tool.name, install=st.tool.install)
    return tc


def unavailable_reason(st: ToolStatus) -> str:
    """``arm-none-eabi-gcc not found: sudo apt-get install -y gcc-arm-none-eabi libnewlib-arm-none-eabi``"""
    return f"{st.tool.name} {st.problem}: {st.tool.install}" if st.tool.install else f"{st.tool.name} {st.problem}"


def toolchain_for(profile: "TargetProfile | str") -> Toolchain | None:
    """:func:`ecu_toolchain`, or None where it raises :class:`~mbd.errors.ToolMissingError`."""
    try:
        return ecu_toolchain(profile)
    except ToolMissingError:
        return None


_REGISTERED = {t.name for t in TOOLS}


def _unregistered(tc: Toolchain) -> Tool:
    """A stand-in registry entry for a compiler :mod:`codegen.tools` does not know (a user's table)."""
    return Tool(tc.cc, (), "the compiler of a target profile", "ROM/RAM of its ECUs")


def interface_probe(component: str) -> str:
    """A C file that defines one object holding exactly the bytes of one state, input, output and
    calibration struct of ``component``: its ``.bss`` is the RAM the caller allocates for one
    instance. (One array of the summed ``sizeof``s rather than four objects, so that the section
    holds no alignment padding between objects: each ``sizeof`` already includes the struct's own
    tail padding, which is the definition used.)"""
    types = " + ".join(f"sizeof({component}_{t}_t)" for t in ("state", "in", "out", "cal"))
    return (f'#include "{component}.h"\n\n'
            f"/* one instance of each struct the caller of {component} allocates */\n"
            f"unsigned char mbd_probe_interface[{types}];\n")


def measure_component_memory(ecu_dir: "str | Path", component: str,
                             profile: "TargetProfile | str") -> MemoryUse | None:
    """ROM and RAM of the generated ``<ecu_dir>/<component>.c`` on the compiler of ``profile``
    (:func:`ecu_toolchain`, the profile's own compiler only). See :class:`MemoryUse` for what is
    counted.

    None when that compiler is not installed (:func:`ecu_toolchain` raises, naming it) or when the
    code does not build on it. A CodegenError when the component's files are not there."""
    ecu_dir = Path(ecu_dir)
    c_file = ecu_dir / f"{component}.c"
    if not c_file.is_file() or not (ecu_dir / f"{component}.h").is_file():
        raise CodegenError(f"{ecu_dir}: no generated component {component} ({component}.c and {component}.h)")
    tc = toolchain_for(resolve_profile(profile))
    if tc is None:
        return None
    obj = measure_size(c_file, ecu_dir, tc.cc, tc.flags, tc.size)
    if obj is None:
        return None
    with tempfile.TemporaryDirectory(prefix="mbd-ram-") as tmp:
        probe = Path(tmp) / f"{component}_ram_probe.c"
        probe.write_text(interface_probe(component), encoding="ascii")
        structs = measure_size(probe, ecu_dir, tc.cc, tc.flags, tc.size)
    if structs is None:
        return None
    interface = structs.data + structs.bss
    frames = stack_frames(c_file, ecu_dir, tc)
    # the component's own functions are entered one at a time (by the scheduler); anything else in
    # the object is a runtime helper the compiler did not inline, which an entry may call: the
    # deepest entry frame plus the deepest helper frame bounds the stack (helpers call nothing)
    entries = [n for f, n in frames if f.startswith(f"{component}_")]
    helpers = [n for f, n in frames if not f.startswith(f"{component}_")]
    stack = max(entries, default=0) + max(helpers, default=0)
    return MemoryUse(rom=obj.rom, ram=obj.ram + interface + stack, compiler=tc.cc, flags=tc.flags, object_size=obj,
                     interface_bytes=interface, stack_bytes=stack, frames=frames)


def stack_frames(c_file: "str | Path", include_dir: "str | Path", tc: Toolchain) -> tuple[tuple[str, int], ...]:
    """The stack frame of each function of ``c_file`` in bytes, as ``tc``'s compiler reports it
    with ``-fstack-usage`` (gcc's ``.su`` file: ``file:line:col:function  bytes  qualifier``).
    Empty when the compiler does not support it. A frame the compiler calls ``dynamic`` (its size
    depends on the arguments: an alloca, a variable-length array, which generated code never has)
    is a :class:`CodegenError`: its worst case is unknown."""
    c_file = Path(c_file)
    with tempfile.TemporaryDirectory(prefix="mbd-stack-") as tmp:
        obj = Path(tmp) / (c_file.stem + ".o")
        cmd = [tc.cc, *tc.flags, "-fstack-usage", "-c", str(c_file), "-o", str(obj), "-I", str(include_dir)]
        if subprocess.run(cmd, capture_output=True, text=True).returncode != 0:
            return ()
        su = obj.with_suffix(".su")
        if not su.is_file():
            return ()
        frames = []
        for line in su.read_text().splitlines():
            parts = line.split("\t")
            if len(parts) < 3:
                continue
            function = parts[0].rsplit(":", 1)[-1]
            if "dynamic" in parts[2] and "bounded" not in parts[2]:
                raise CodegenError(f"{c_file.name}: {function} has a stack frame of unbounded size ({parts[2]})")
            frames.append((function, int(parts[1])))
    return tuple(frames)


# ===================================================================== the one way they are printed
def toolchain_label(compiler: str, flags: tuple[str, ...]) -> str:
    """``arm-none-eabi-gcc -Os``: the compiler and its optimization level, as the figures are labelled."""
    return " ".join([compiler, *(f for f in flags if f.startswith("-O"))])


def memory_text(component: str, mem: MemoryUse) -> str:
    """``cruise_ctrl ROM 218 B RAM 40 B (arm-none-eabi-gcc -Os)``: how ``mbd codegen`` and ``mbd
    verify`` print a component's figures."""
    return f"{component} ROM {mem.rom} B RAM {mem.ram} B ({toolchain_label(mem.compiler, mem.flags)})"


def unavailable_text(error: ToolMissingError) -> str:
    """``size: n/a (arm-none-eabi-gcc not found: sudo apt-get install -y gcc-arm-none-eabi ...)``"""
    return f"size: n/a ({error})"
