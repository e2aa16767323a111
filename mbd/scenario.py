"""Scenarios and loops: what a model module offers to ``mbd sim``, ``mbd sil`` and ``mbd verify``.

A model module (e.g. ``models.cruise_control``) defines ``SCENARIOS``, a dict of name ->
:class:`Scenario`. Each scenario builds its own closed-loop diagram, so the same harness can be
run with the controller component in any mode. It may define ``LOOPS``, a dict of name ->
:class:`Loop`, the feedback loops that frequency-domain requirements linearize.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from types import ModuleType
from typing import Callable

from mbd.diagram import Diagram
from mbd.errors import MbdError, ModelError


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


@dataclass(frozen=True)
class Loop:
    """A feedback loop of the model, for frequency-domain requirements.

    ``build(op)`` returns the loop's open-loop transfer (a ``control`` LTI system, continuous or
    discrete; the negative feedback is implied: the closed loop is ``L / (1 + L)``) linearized at
    the operating point ``op``: the values of the scenario's logged signals at one instant of a
    MIL-float run, by name."""

    name: str
    description: str
    build: Callable[[dict[str, float]], object]


def loops_of(module: ModuleType) -> dict[str, Loop]:
    """The model module's ``LOOPS`` (name -> :class:`Loop`); empty when it defines none."""
    loops = getattr(module, "LOOPS", {})
    if not isinstance(loops, dict) or not all(isinstance(v, Loop) for v in loops.values()):
        raise ModelError(f"model module {module.__name__!r}: LOOPS must be a dict of mbd.scenario.Loop")
    return loops


def load_model_module(name: str) -> ModuleType:
    """Import a model module by dotted name, with a clear error."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as e:
        if e.name and (name == e.name or name.startswith(e.name + ".")):
            raise ModelError(f"no model module {name!r} (is it on the Python path?)") from None
        raise ModelError(f"model module {name!r} failed to import: {e}") from None
    except SyntaxError as e:
        raise ModelError(f"{e.filename}:{e.lineno}: syntax error in model module {name!r}: {e.msg}") from None
    except MbdError:
        raise
    except Exception as e:  # the model file's own error, reported as such
        raise ModelError(f"model module {name!r} failed to import: {type(e).__name__}: {e}") from None


def build_scenario(module: ModuleType, sc: "Scenario") -> Diagram:
    """Build a scenario's diagram; an error in the model's own code becomes a ModelError."""
    try:
        model = sc.build()
    except MbdError:
        raise
    except Exception as e:
        raise ModelError(f"{module.__name__}: scenario {sc.name!r} could not be built: "
                         f"{type(e).__name__}: {e}") from None
    if not isinstance(model, Diagram):
        raise ModelError(f"{module.__name__}: scenario {sc.name!r} built {type(model).__name__}, not a Diagram")
    return model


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
