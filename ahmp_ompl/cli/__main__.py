"""``python -m ahmp_ompl.cli``: the ``ahmp`` command."""

from __future__ import annotations

from .main import main

main()
