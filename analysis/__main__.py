"""``python -m analysis``: the ``safeswarm analyse`` command (see :mod:`analysis.cli`)."""

from safeswarm.cli import module_main

raise SystemExit(module_main("analyse"))
