"""The ``ahmp`` command line (``ahmp = "ahmp_ompl.cli:main"``).

Modules, each importing only the ones listed before it: :mod:`.common` (exit codes, path checks,
atomic writes, robot arguments), :mod:`.trajectory` (Ruckig outputs and ``--verify``), :mod:`.ahmp`
(experience store: ``roadmap build``, ``inspect``, ``plan --planner ahmp``), :mod:`.bench`
(``ahmp bench``), :mod:`.plan` (goals and legs of ``ahmp plan``), :mod:`.main` (the parser,
``plan``, ``demo``, :func:`run`, :func:`main`).
"""

from __future__ import annotations

from .main import build_parser, main, run

__all__ = ["build_parser", "main", "run"]
