"""Files shipped with the package: the UVMS and Alpha 5 URDFs and the scenes.

In a wheel they live in ``ahmp_ompl/_data/urdf``; in a source checkout (editable install) they are
the repository's top-level ``urdf/`` folder.
"""

from __future__ import annotations

from pathlib import Path

from .errors import InputError

_PACKAGE = Path(__file__).resolve().parent


def data_dir() -> Path:
    """The folder holding the shipped URDFs (with ``scenes/`` inside)."""
    for cand in (_PACKAGE / "_data" / "urdf", _PACKAGE.parent / "urdf"):
        if (cand / "uvms.urdf").is_file():
            return cand
    raise InputError("the shipped robot files are missing from this installation of ahmp_ompl")


def default_robot() -> Path:
    """The default robot: BlueROV2 Heavy + Reach Alpha 5 (``uvms.urdf``)."""
    return data_dir() / "uvms.urdf"


def wholebody_robot() -> Path:
    """The whole-body UVMS: the BlueROV2 Heavy's x, y, heave and yaw plus the Alpha 5
    (``uvms_wholebody.urdf``, 8 planning joints)."""
    return data_dir() / "uvms_wholebody.urdf"


def default_scene() -> Path:
    """The default scene: the paper's 3.5 x 3.0 x 2.5 m test tank with two obstacles."""
    return data_dir() / "scenes" / "tank.yaml"
