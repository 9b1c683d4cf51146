"""Every default has one owner: the roadmap's knobs (k, connect_k, size, seed) are written once,
in :class:`~ahmp_ompl.roadmap.RoadmapOptions`, and read from there everywhere else."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "ahmp_ompl"
OWNED = {"k_neighbors", "connect_k", "max_samples", "seed"}


@pytest.mark.parametrize("module", ["ahmp/options.py", "bench/config.py"])
def test_roadmap_defaults_are_not_repeated_as_literals(module: str) -> None:
    """No options class outside the roadmap writes a literal default for a knob it owns."""
    tree = ast.parse((PACKAGE / module).read_text(encoding="utf-8"))
    literal = [node.target.id for node in ast.walk(tree)
               if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
               and node.target.id in OWNED and isinstance(node.value, ast.Constant) and node.value.value is not None]
    assert literal == [], f"{module} repeats the default of {literal}: read it from RoadmapOptions"


def test_cli_roadmap_k_follows_the_options() -> None:
    """``ahmp roadmap build --k`` defaults to the options' k, not a literal of its own."""
    source = (PACKAGE / "cli" / "ahmp.py").read_text(encoding="utf-8")
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and node.args[0].value in ("--k", "--seed"):
            default = next(k.value for k in node.keywords if k.arg == "default")
            assert not isinstance(default, ast.Constant), ast.unparse(node)
