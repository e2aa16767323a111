"""Compile a cffi builder into a uniquely named extension in a temporary folder and import it."""
from __future__ import annotations

import importlib.util
import uuid
from pathlib import Path
from typing import Any

import cffi


def load_extension(ffi: cffi.FFI, prefix: str, tmp: Path, source: str, **kwargs: Any) -> tuple[Any, Any]:
    """``ffi.set_source`` + ``compile`` + import of the built file (by its path, so that nothing
    is added to ``sys.path``); returns the built module's (ffi, lib)."""
    name = f"_{prefix}_{uuid.uuid4().hex[:8]}"
    ffi.set_source(name, source, **kwargs)
    built_file = ffi.compile(tmpdir=str(tmp))
    spec = importlib.util.spec_from_file_location(name, built_file)
    if spec is None or spec.loader is None:
        raise ImportError(f"{built_file}: not an importable extension module")
    built = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(built)
    return built.ffi, built.lib
