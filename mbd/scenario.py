"""Scenarios: what a model module offers to ``mbd sim``.

A model module (e.g. ``models.cruise_control``) defines ``SCENARIOS``, a dict of name ->
:class:`Scenario`. Each scenario builds its own closed-loop diagram, so the same harness can be
run with the controller component in any mode.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from types import ModuleType
from typing import Callable

from mbd.diagram import Diagram
from mbd.errors import ModelError


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    t_end: float
    build: Callable[[], Diagram]
    #: fixed solver step in seconds (None: the base tick)
    dt: float | None = None
    #: signals to plot (None: every logged signal)
    plot: tuple[str, ...] | None = None
    tags: tuple[str, ...] = field(default_factory=tuple)


def load_model_module(name: str) -> ModuleType:
    """Import a model module by dotted name, with a clear error."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as e:
        if e.name and (name == e.name or name.startswith(e.name + ".")):
            raise ModelError(f"no model module {name!r} (is it on the Python path?)") from None
        raise


def scenarios_of(module: ModuleType) -> dict[str, Scenario]:
    sc = getattr(module, "SCENARIOS", None)
    if not isinstance(sc, dict) or not all(isinstance(v, Scenario) for v in sc.values()):
        raise ModelError(f"model module {module.__name__!r} defines no SCENARIOS dict of Scenario objects")
    return sc


def get_scenario(module: ModuleType, name: str) -> Scenario:
    sc = scenarios_of(module)
    if name not in sc:
        raise ModelError(f"model {module.__name__!r} has no scenario {name!r}; "
                         f"available: {', '.join(sc) or 'none'}")
    return sc[name]
