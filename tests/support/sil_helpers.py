"""What the SIL build tests run in a sanitized subprocess (``sil.build.run_sanitized``) and in this
one: random stored inputs for a built component, and the trace of its outputs and states.

Only the standard library and ``sil.build`` are imported, so a process with the ASan runtime
preloaded starts quickly."""
from __future__ import annotations

import random

from sil.build import BuiltComponent, build_component, build_unit

#: the stored range of each C type a generated struct member can have
CTYPE_RANGE = {
    "bool": (0, 1), "int8_t": (-2 ** 7, 2 ** 7 - 1), "uint8_t": (0, 2 ** 8 - 1),
    "int16_t": (-2 ** 15, 2 ** 15 - 1), "uint16_t": (0, 2 ** 16 - 1),
    "int32_t": (-2 ** 31, 2 ** 31 - 1), "uint32_t": (0, 2 ** 32 - 1),
    "int64_t": (-2 ** 63, 2 ** 63 - 1), "uint64_t": (0, 2 ** 64 - 1),
}


def random_inputs(built: BuiltComponent, n: int, seed: int) -> list[list[int]]:
    """``n`` steps of stored inputs over each member's whole range, one in twenty an extreme or 0."""
    rng = random.Random(seed)
    ranges = [CTYPE_RANGE[e.ctype] for e in built.manifest.inputs]
    rows = []
    for _ in range(n):
        row = []
        for lo, hi in ranges:
            row.append(rng.choice((lo, hi, 0)) if rng.random() < 0.05 else rng.randint(lo, hi))
        rows.append(row)
    return rows


def schedule(built: BuiltComponent) -> list[tuple[int, int]]:
    """(period, offset) in base ticks of each rate, in the order of ``built.steps``."""
    by_function = {r.function: (r.period_ticks, r.offset_ticks) for r in built.manifest.rates}
    return [by_function[f"{built.component}_step_{s}"] for s in built.rates]


def trace(built: BuiltComponent, inputs: list[list[int]]) -> list[list[int]]:
    """After every base tick: every output member, then every state member."""
    state, cal, inp, out = built.new_state(), built.default_cal(), built.new_inputs(), built.new_outputs()
    in_names, out_names, st_names = built.fields("in"), built.fields("out"), built.fields("state")
    due = list(zip(built.steps, schedule(built)))
    rows = []
    for k, row in enumerate(inputs):
        for name, v in zip(in_names, row):
            setattr(inp, name, v)
        for step, (period, offset) in due:
            if k >= offset and (k - offset) % period == 0:
                step(state, cal, inp, out)
        rows.append([getattr(out, n) for n in out_names] + [getattr(state, n) for n in st_names])
    return rows


def run_component(ecu_dir: str, component: str, variant: str, cache_dir: str, n: int, seed: int) -> dict:
    """Build (from the cache) and step a component with random inputs; its trace and whether the
    build came from the cache."""
    built = build_component(ecu_dir, component, variant, cache_dir)
    return {"from_cache": built.from_cache, "trace": trace(built, random_inputs(built, n, seed))}


def call_unit(name: str, source: str, cdef: str, cache_dir: str, function: str, *args: int) -> int:
    """Call ``function(*args)`` of a C unit built with the sanitize variant."""
    unit = build_unit(name, source, (), "sanitize", cache_dir, cdef)
    return getattr(unit.lib, function)(*args)


def read_past_end(name: str, source: str, cdef: str, cache_dir: str, length: int, index: int) -> int:
    """``read_at(p, index)`` of a unit on a buffer of ``length`` ints made here (by ``ffi.new``)."""
    unit = build_unit(name, source, (), "sanitize", cache_dir, cdef)
    buf = unit.ffi.new("int[]", list(range(length)))
    return unit.lib.read_at(buf, index)
