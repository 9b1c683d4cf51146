"""Minimal SRDF reading: named joint states (``<group_state>``), the links and the joints of a group.

The ``<disable_collisions>`` entries are read here and applied by :mod:`ahmp_ompl.selfcollision`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .errors import InputError
from .robot import RobotModel


def read_group_state(path: Path, name: str, robot: RobotModel) -> np.ndarray | None:
    """Planning configuration of the SRDF group state ``name``, or ``None`` if it has none.

    Joints the state does not mention take the robot's default (:meth:`RobotModel.home`);
    joints it names that are not planning joints are ignored.
    """
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"cannot read SRDF {path}: {exc}") from exc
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


def _root(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"cannot read SRDF {path}: {exc}") from exc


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
