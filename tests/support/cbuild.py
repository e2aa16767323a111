"""Compile a cffi builder into a uniquely named extension in a temporary folder and import it."""
from __future__ import annotations

import importlib
import sys
import uuid
from pathlib import Path

import cffi


def load_extension(ffi: cffi.FFI, prefix: str, tmp: Path, source: str, **kwargs):
    """``ffi.set_source`` + ``compile`` + import; returns the built module's (ffi, lib)."""
    name = f"_{prefix}_{uuid.uuid4().hex[:8]}"
    ffi.set_source(name, source, **kwargs)
    ffi.compile(tmpdir=str(tmp))
    sys.path.insert(0, str(tmp))
    try:
        built = importlib.import_module(name)
    finally:
        sys.path.remove(str(tmp))
    return built.ffi, built.lib
