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
from typing import TYPE_CHECKING, Any, Callable

from mbd.diagram import Diagram
from mbd.errors import MbdError, ModelError

if TYPE_CHECKING:
    from mbd.simulate import SimResult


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


# ===================================================================== loops, through python-control
def operating_point(result: "SimResult", at: float) -> tuple[float, dict[str, float]]:
    """The operating point a :class:`Loop` is linearized at: the time of the sample of ``result``
    nearest to ``at`` seconds (the first of two equally near), and every logged signal's value
    there, by name. The margin requirements (``vmodel`` ``margin``) use this rule."""
    k = int(abs(result.time - at).argmin())
    return float(result.time[k]), {n: float(result.signals[n][k]) for n in result.names}


def linearized_loop(module: ModuleType, loop: str, scenario: str | None = None, at: float | None = None) -> Any:
    """The open loop ``loop`` of a model module's ``LOOPS`` as a python-control LTI system,
    built at the operating point of a MIL-float run of ``scenario`` (default: the module's first
    scenario) at ``at`` seconds (default: the scenario's end, where it is settled):
    ``LOOPS[loop].build(operating_point(run, at)[1])``. An unknown loop or scenario, or a
    ``build`` that fails, is a ModelError."""
    from mbd.simulate import Simulator   # (mbd.simulate imports the compiler: only when a loop is asked for)

    loops = loops_of(module)
    if loop not in loops:
        raise ModelError(f"model {module.__name__!r} has no loop {loop!r}; LOOPS: {', '.join(loops) or 'none'}")
    scenarios = scenarios_of(module)
    sc = get_scenario(module, scenario) if scenario is not None else next(iter(scenarios.values()))
    when = sc.t_end if at is None else float(at)
    if not 0 <= when <= sc.t_end:
        raise ModelError(f"{module.__name__}: {when:g} s is not inside scenario {sc.name!r} ({sc.t_end:g} s)")
    result = Simulator(build_scenario(module, sc), mode="float", dt=sc.dt, diagnostics="off").run(sc.t_end)
    _, op = operating_point(result, when)
    return call_user_code(loops[loop].build, f"{module.__name__}: loop {loop!r}", op)


def loop_margins(module: ModuleType, loop: str, scenario: str | None = None, at: float | None = None
                 ) -> tuple[float, float, float, float, float, float]:
    """``control.stability_margins`` of :func:`linearized_loop`: python-control's
    ``(gm, pm, sm, wpc, wgc, wms)`` (gain margin as a factor, phase margin in degrees,
    stability margin, and their frequencies in rad/s)."""
    import control   # lazy: python-control costs about half a second to import

    return tuple(float(x) for x in control.stability_margins(linearized_loop(module, loop, scenario, at)))  # type: ignore[return-value]


def bode(module: ModuleType, loop: str, scenario: str | None = None, at: float | None = None, **kwargs: Any) -> Any:
    """``control.bode_plot`` of :func:`linearized_loop` (margins marked: ``display_margins=True``
    unless ``kwargs`` say otherwise): python-control's result, on the current matplotlib figure
    and backend (nothing is chosen or closed here)."""
    import control

    kwargs.setdefault("display_margins", True)
    return control.bode_plot(linearized_loop(module, loop, scenario, at), **kwargs)
