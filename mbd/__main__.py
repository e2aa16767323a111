"""``python -m mbd``: the ``mbd`` command line, the same as the ``mbd`` console script
(:func:`vmodel.cli.main`), for an environment whose ``bin/`` is not on ``PATH``.

This is an entry point, not library code: nothing imports it, and it is the only module of ``mbd``
that reaches up the layers, to ``vmodel.cli`` alone, and only when run (inside :func:`_main`, so
that importing ``mbd`` or ``mbd.__main__`` by accident loads nothing of the layers above).
``tests/test_layers.py`` allows exactly that edge (``docs/layers.md``, "Entry points")."""
from __future__ import annotations

import sys


def _main() -> int:
    from vmodel.cli import main   # the entry point's one upward import (docs/layers.md)

    return main()


if __name__ == "__main__":
    sys.exit(_main())
