"""Minimal SRDF reading: finding the SRDF of a URDF, named joint states (``<group_state>``),
the links and the joints of a group, and the ``<disable_collisions>`` entries (applied by
:mod:`ahmp_ompl.collision.selfcollision`).

Where an SRDF is looked for (:func:`find_srdf`), first match wins: ``<stem>.srdf`` next to the
URDF; ``../srdf/<stem>.srdf`` and ``../config/<stem>.srdf`` (the ``robot_description/urdf/`` +
``srdf/`` layout of description packages, and MoveIt config packages); the only ``.srdf`` file in
``../srdf/`` (``panda_collision.urdf`` next to ``srdf/panda.srdf``).

Which named state is the default start (:func:`choose_home`): ``home``, else ``ready``, else
``default``, else the state that sets the most planning joints (file order breaks ties).
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .errors import InputError
from .robot import RobotModel

logger = logging.getLogger(__name__)

#: Names of the group state used as the default start, in order of preference.
HOME_STATE_NAMES = ("home", "ready", "default")
#: Folders (relative to the URDF's folder) where ``<stem>.srdf`` is looked for, in order.
SRDF_FOLDERS = (".", "../srdf", "../config")


def find_srdf(urdf: Path) -> Path | None:
    """The SRDF that belongs to ``urdf`` (see the module docstring for where it is looked for),
    or ``None``."""
    folder = urdf.parent
    for rel in SRDF_FOLDERS:
        candidate = (folder / rel / f"{urdf.stem}.srdf").resolve() if rel != "." else urdf.with_suffix(".srdf")
        if candidate.is_file():
            return candidate
    srdf_dir = folder / "../srdf"
    found = sorted(srdf_dir.glob("*.srdf")) if srdf_dir.is_dir() else []
    if len(found) == 1:
        return found[0].resolve()
    return None


def _root(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"cannot read SRDF {path}: {exc}") from exc


def read_group_states(path: Path, robot: RobotModel) -> dict[str, tuple[np.ndarray, int]]:
    """Every named ``<group_state>`` of an SRDF, in file order: name -> (planning configuration,
    number of planning joints the state sets).

    States of one name in several groups are merged; joints no state of that name mentions take
    the robot's default (:meth:`RobotModel.home`); joints that are not planning joints are
    ignored. Values are not checked against the limits here (the caller validates the state it
    uses, naming the joint).

    Raises:
        InputError: the file cannot be read, or a joint value is not a number.
    """
    root = _root(path)
    out: dict[str, tuple[np.ndarray, int]] = {}
    for state in root.iter("group_state"):
        name = state.get("name")
        if not name:
            continue
        q, n_set = out.get(name, (robot.home(), 0))
        for joint in state.iter("joint"):
            jname, value = joint.get("name"), joint.get("value")
            if jname in robot.joint_names and value is not None:
                try:
                    q[robot.joint_names.index(jname)] = float(value.split()[0])
                except (ValueError, IndexError) as exc:
                    raise InputError(f"SRDF {path}: group_state {name!r} joint {jname!r}: bad value {value!r}") from exc
                n_set += 1
        out[name] = (q, n_set)
    return out


def choose_home(states: Mapping[str, tuple[np.ndarray, int]]) -> str | None:
    """The name of the state used as the default start (see the module docstring), ``None`` when
    no state sets a planning joint."""
    useful = {name: n for name, (_, n) in states.items() if n > 0}
    for name in HOME_STATE_NAMES:
        if name in useful:
            return name
    if not useful:
        return None
    best = max(useful.values())
    return next(name for name, n in useful.items() if n == best)


def read_group_state(path: Path, name: str, robot: RobotModel) -> np.ndarray | None:
    """Planning configuration of the SRDF group state ``name``, or ``None`` if it has none.

    Joints the state does not mention take the robot's default (:meth:`RobotModel.home`);
    joints it names that are not planning joints are ignored.
    """
    root = _root(path)
    q = robot.home()
    found = False
    for state in root.iter("group_state"):
        if state.get("name") != name:
            continue
        found = True
        for joint in state.iter("joint"):
            jname, value = joint.get("name"), joint.get("value")
            if jname in robot.joint_names and value is not None:
                try:
                    q[robot.joint_names.index(jname)] = float(value.split()[0])
                except ValueError as exc:
                    raise InputError(f"SRDF {path}: group_state {name!r} joint {jname!r}: bad value {value!r}") from exc
    return q if found else None


def group_names(path: Path) -> tuple[str, ...]:
    """Names of the SRDF's top-level ``<group>`` elements, in file order."""
    return tuple(str(g.get("name")) for g in _root(path).findall("group") if g.get("name"))


def read_group_joints(path: Path, name: str) -> tuple[str, ...] | None:
    """The joints of SRDF group ``name`` in file order, subgroups (``<group name=..>`` inside a
    group) expanded in place; ``None`` if there is no such group.

    Raises:
        InputError: the file cannot be read, or the groups nest in a cycle.
    """
    groups = {str(g.get("name")): g for g in _root(path).findall("group") if g.get("name")}

    def expand(gname: str, seen: tuple[str, ...]) -> list[str]:
        if gname in seen:
            raise InputError(f"SRDF {path}: group {gname!r} contains itself ({' -> '.join((*seen, gname))})")
        if gname not in groups:
            raise InputError(f"SRDF {path}: group {seen[-1]!r} names unknown group {gname!r}")
        out: list[str] = []
        for el in groups[gname]:
            if el.tag == "joint" and el.get("name"):
                out.append(str(el.get("name")))
            elif el.tag == "group" and el.get("name"):
                out.extend(expand(str(el.get("name")), (*seen, gname)))
        return out

    if name not in groups:
        return None
    joints = expand(name, ())
    return tuple(dict.fromkeys(joints))  # a joint listed twice is planned once


def read_group_state_values(path: Path, name: str) -> dict[str, float]:
    """``{joint: value}`` of every ``<group_state name=name>`` in the SRDF (all groups merged;
    empty when there is none)."""
    out: dict[str, float] = {}
    for state in _root(path).iter("group_state"):
        if state.get("name") != name:
            continue
        for joint in state.iter("joint"):
            jname, value = joint.get("name"), joint.get("value")
            if jname and value is not None:
                try:
                    out[jname] = float(value.split()[0])
                except ValueError as exc:
                    raise InputError(f"SRDF {path}: group_state {name!r} joint {jname!r}: bad value {value!r}") from exc
    return out


def read_group_links(path: Path, name: str, robot: RobotModel) -> tuple[str, ...] | None:
    """The ``<link>`` members of SRDF group ``name`` (``None`` if there is no such group).

    Raises:
        InputError: a listed link does not exist in the robot.
    """
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"cannot read SRDF {path}: {exc}") from exc
    for group in root.iter("group"):
        if group.get("name") != name:
            continue
        links = tuple(str(el.get("name")) for el in group.iter("link") if el.get("name"))
        unknown = [lk for lk in links if lk not in robot.link_names]
        if unknown:
            raise InputError(f"SRDF {path}: group {name!r} names unknown link(s) {unknown}")
        return links
    return None


def read_disabled_collisions(path: Path) -> tuple[tuple[str, str, str], ...]:
    """The ``<disable_collisions link1=.. link2=.. reason=..>`` entries of an SRDF, in file order
    (``reason`` is ``""`` when the entry has none).

    Raises:
        InputError: the file cannot be read or is not valid XML.
    """
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"SRDF {path} is not valid XML: {exc}") from exc
    except OSError as exc:
        raise InputError(f"cannot read SRDF {path}: {exc}") from exc
    out = []
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        if a and b:
            out.append((a, b, el.get("reason") or ""))
    return tuple(out)
