"""What the command line prints to a terminal: verdicts in colour, or plain.

Colour is decided once per command (:func:`use_color`) and passed down as a flag, so every renderer
is a pure function of its data and that flag (the tests read the plain text, and one test the
escapes). The rules, in order:

1. ``--color always`` / ``--color never`` on the command line: what it says;
2. ``NO_COLOR`` set to any non-empty value (https://no-color.org): no colour;
3. ``FORCE_COLOR`` set to a non-empty value other than ``0`` / ``false`` (the convention of
   Node, pytest, rich and most CLIs): colour, even into a pipe (a CI log that renders ANSI);
4. otherwise (``--color auto``, the default): colour only when stdout is a terminal and
   ``TERM`` is not ``dumb``.

Only the verdict words are coloured (``PASS`` green, ``FAIL`` and ``DIFFERS`` red, ``ERROR``,
``INCONCLUSIVE``, ``UNTESTED`` and ``STALE`` yellow), so that a table's columns stay aligned:
a cell is padded on its plain text, then painted."""
from __future__ import annotations

import os
from typing import Mapping, TextIO

COLOR_CHOICES = ("auto", "always", "never")

_GREEN, _RED, _YELLOW, _RESET = "\033[1;32m", "\033[1;31m", "\033[1;33m", "\033[0m"
#: the colour of each verdict word; any other word a verdict can be (a verdict added later) is
#: shown as a warning: it is not a pass
_STYLE = {"PASS": _GREEN, "OK": _GREEN, "FAIL": _RED, "DIFFERS": _RED}


def use_color(choice: str | None, stream: TextIO, environ: Mapping[str, str] | None = None) -> bool:
    """Whether to colour what is written to ``stream`` (the rules are in the module docstring);
    ``choice`` is ``--color``'s value (None: ``auto``)."""
    env = os.environ if environ is None else environ
    if choice == "always":
        return True
    if choice == "never":
        return False
    if env.get("NO_COLOR"):
        return False
    force = env.get("FORCE_COLOR", "")
    if force and force.lower() not in ("0", "false"):
        return True
    if env.get("TERM") == "dumb":
        return False
    try:
        return stream.isatty()
    except (AttributeError, ValueError):   # a replaced or closed stream
        return False


def paint(word: str, color: bool, style_of: str | None = None) -> str:
    """``word`` in its verdict colour when ``color`` is true, else unchanged. ``style_of`` is the
    verdict word that decides the colour when ``word`` is longer (``"FAIL in 3.1 s"``)."""
    if not color or not word:
        return word
    return f"{_STYLE.get((style_of or word).upper(), _YELLOW)}{word}{_RESET}"


def pad_painted(word: str, width: int, color: bool) -> str:
    """``word`` padded to ``width`` columns on its plain text, then painted."""
    return paint(word, color) + " " * max(0, width - len(word))
