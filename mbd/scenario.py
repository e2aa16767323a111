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


def raised(e: BaseException) -> str:
    """What user code raised, for a message: ``RuntimeError: bad model file``, or for a
    ``sys.exit(0)`` ``SystemExit(0) (a sys.exit() call)``."""
    if isinstance(e, SystemExit):
        return f"SystemExit({e.code!r}) (a sys.exit() call)"
    return f"{type(e).__name__}: {e}" if str(e) else type(e).__name__


def import_user_module(name: str, what: str = "model module", missing_ok: bool = False) -> ModuleType | None:
    """Import a module of the user's (a model module, the ECU map) by dotted
    name; every way its import can fail is a :class:`~mbd.errors.ModelError` naming ``what`` and
    ``name``: not found, a syntax error, and any exception its code raises, ``SystemExit`` (a
    ``sys.exit()`` at module level) included -- a module that exits while being imported must not
    end a run with its exit status, as if whatever was to be checked had passed. Only
    ``KeyboardInterrupt`` (the user's Ctrl-C) is let through. With ``missing_ok`` a module that
    does not exist (as opposed to one that fails) gives None."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as e:
        if e.name and (name == e.name or name.startswith(e.name + ".")):
            if missing_ok:
                return None
            raise ModelError(f"no {what} {name!r} (is it on the Python path?)") from None
        raise ModelError(f"{what} {name!r} failed to import: {e}") from None
    except SyntaxError as e:
        raise ModelError(f"{e.filename}:{e.lineno}: syntax error in {what} {name!r}: {e.msg}",
                         file=e.filename) from None
    except MbdError:
        raise
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # the module's own error (or exit), reported as such
        raise ModelError(f"{what} {name!r} failed to import: {raised(e)}") from None


def load_model_module(name: str) -> ModuleType:
    """Import a model module by dotted name, with a clear error (:func:`import_user_module`)."""
    module = import_user_module(name, "model module")
    assert module is not None   # (missing_ok is False)
    return module


def call_user_code(fn: Callable, what: str, *args):
    """``fn(*args)``, a function of the user's (an ECU map entry's ``build``); whatever it raises
    (``SystemExit`` included, ``KeyboardInterrupt`` and ``MbdError`` passed through) becomes a
    ModelError ``<what>: <what it raised>``."""
    try:
        return fn(*args)
    except (MbdError, KeyboardInterrupt):
        raise
    except BaseException as e:
        raise ModelError(f"{what}: {raised(e)}") from None


def build_scenario(module: ModuleType, sc: "Scenario") -> Diagram:
    """Build a scenario's diagram; an error in the model's own code (``SystemExit`` included,
    ``KeyboardInterrupt`` not) becomes a ModelError."""
    try:
        model = sc.build()
    except MbdError:
        raise
    except KeyboardInterrupt:
        raise
    except BaseException as e:
        raise ModelError(f"{module.__name__}: scenario {sc.name!r} could not be built: {raised(e)}") from None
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
