"""An ECU and the components it runs: the unit ``mbd codegen`` generates one folder of C for.

An :class:`ECU` is a name (it becomes the folder ``generated_c/<name>/`` and the prefix of the
scheduler's functions), a target profile (``codegen.profiles``; its ``base_rate`` is the period of
the scheduler tick) and the components it runs, each with the period it runs at. The period is
stated in the ECU map, where an integrator reads it, and checked against the component's own
sample time when the code is generated. A project's ECU map (``ECUS``: name -> :class:`ECU`) is
data, e.g. ``models/ecus.py``, named by the ``[tool.mbd]`` configuration.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Union

from codegen.names import c_identifier
from codegen.profiles import TargetProfile
from mbd.block import seconds_to_fraction
from mbd.diagram import Component
from mbd.errors import ModelError

ComponentSource = Union[Component, Callable[[], Component]]


@dataclass(frozen=True)
class ECUComponent:
    """A component an ECU runs: a :class:`Component` or a factory returning one, and its period in
    seconds (``None``: whatever the component declares)."""

    source: ComponentSource
    period: float | None = None

    def build(self) -> Component:
        comp = self.source() if not isinstance(self.source, Component) and callable(self.source) else self.source
        if not isinstance(comp, Component):
            raise ModelError(f"an ECU component must be a Component or a factory returning one, got {comp!r}")
        if self.period is not None and comp.sample_time.exact_period != seconds_to_fraction(self.period):
            raise ModelError(f"component {comp.name!r} runs every {comp.sample_time.period:.12g} s, but the ECU map "
                             f"says {self.period:.12g} s")
        return comp


@dataclass(frozen=True)
class ECU:
    """An electronic control unit: its name, the target it is built for and what it runs.

    ``components`` accepts :class:`ECUComponent` entries, bare components or factories, and
    ``(source, period)`` pairs; they are stored as a tuple of :class:`ECUComponent`.
    """

    name: str
    profile: TargetProfile
    components: tuple[ECUComponent, ...]
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or c_identifier(self.name) != self.name:
            raise ModelError(f"ECU name {self.name!r} must be a plain C identifier (it names a folder and C "
                             f"functions); use {c_identifier(self.name)!r}")
        if not isinstance(self.profile, TargetProfile):
            raise ModelError(f"ECU {self.name}: profile must be a codegen.profiles.TargetProfile")
        entries = []
        for c in self.components:
            if isinstance(c, ECUComponent):
                entries.append(c)
            elif isinstance(c, tuple) and len(c) == 2:
                entries.append(ECUComponent(c[0], float(c[1])))
            else:
                entries.append(ECUComponent(c))
        if not entries:
            raise ModelError(f"ECU {self.name} runs no component")
        object.__setattr__(self, "components", tuple(entries))

    @property
    def base_rate(self) -> float:
        return self.profile.base_rate
