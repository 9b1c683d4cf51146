"""Minimal SRDF reading: finding the SRDF of a URDF, named joint states (``<group_state>``),
the links and the joints of a group, and the ``<disable_collisions>`` entries (applied by
:mod:`ahmp_ompl.collision.selfcollision`).

Where an SRDF is looked for (:func:`find_srdf`), first match wins: ``<stem>.srdf`` next to the
URDF; ``../srdf/<stem>.srdf`` and ``../config/<stem>.srdf`` (the ``robot_description/urdf/`` +
``srdf/`` layout of description packages, and MoveIt config packages); the only ``.srdf`` file in
``../srdf/`` (``panda_collision.urdf`` next to ``srdf/panda.srdf``).

Which named state is the default start (:func:`choose_home`): ``home``, else ``ready``, else
``default``, else the state that sets the most planning joints (file order breaks ties).

Which joints are planned when no group is named (:func:`default_arm_group`): on a robot with a
hand, the SRDF's arm group (the hand moves only when asked); else every movable joint.

Writing: :func:`merge_disabled_collisions` replaces the computed self-collision matrix of an
existing SRDF and keeps everything else.
"""

from __future__ import annotations

import logging
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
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


# ---------------------------------------------------------------------------- writing the matrix
#: ``<disable_collisions>`` reasons that MoveIt's Setup Assistant computes (compared lower-case):
#: the matrix ``ahmp robot srdf`` recomputes, so such entries of an existing SRDF are replaced.
#: Any other reason (``User``, none, ...) is someone's decision and is kept as written.
COMPUTED_REASONS = ("adjacent", "always", "default", "never")
#: Comments around the block ``ahmp robot srdf`` writes; a later run replaces what lies between.
BLOCK_BEGIN = "<!-- ahmp robot srdf: self-collision matrix (begin; regenerated by ahmp robot srdf)"
BLOCK_END = "<!-- ahmp robot srdf: self-collision matrix (end) -->"

_BLOCK_RE = re.compile(r"[ \t]*" + re.escape(BLOCK_BEGIN) + r".*?" + re.escape(BLOCK_END) + r"[ \t]*\n?", re.S)
_ENTRY_RE = re.compile(r"[ \t]*<disable_collisions\b[^>]*?(?:/>|>\s*</disable_collisions\s*>)[ \t]*\n?", re.S)
_COMMENT_RE = re.compile(r"<!--.*?-->", re.S)


@dataclass(frozen=True)
class SrdfMerge:
    """What :func:`merge_disabled_collisions` wrote.

    Attributes:
        text: the new SRDF document.
        kept: element tag -> how many of the input's top-level elements were kept (``group``,
            ``group_state``, ``end_effector``, ``disable_collisions`` with a user reason...).
        replaced: SRDF reason -> how many of the input's computed ``<disable_collisions>`` entries
            (MoveIt's or an earlier run's) the new block replaced.
        written: entries in the new block.
    """

    text: str
    kept: Mapping[str, int]
    replaced: Mapping[str, int]
    written: int


def merge_disabled_collisions(
    existing: str | None, entries: Sequence[tuple[str, str, str]], robot_name: str, summary: str
) -> SrdfMerge:
    """``existing`` SRDF text with its computed self-collision matrix replaced by ``entries``
    (``(link1, link2, reason)``), everything else kept as written (groups, group states, end
    effectors, virtual and passive joints, comments, user ``<disable_collisions>`` entries).

    Replaced: the block an earlier ``ahmp robot srdf`` wrote (between :data:`BLOCK_BEGIN` and
    :data:`BLOCK_END`) and entries whose reason is one MoveIt computes (:data:`COMPUTED_REASONS`).
    The new block goes where the first replaced entry was, else before ``</robot>``. A pair the
    input keeps as a user entry is not written twice. ``existing`` ``None``: a new document.

    Raises:
        InputError: ``existing`` is not an SRDF (not XML, or its root is not ``<robot>``).
    """
    from xml.sax.saxutils import quoteattr  # noqa: PLC0415 - urllib.request behind it; only here

    if existing is None:
        existing = f'<?xml version="1.0"?>\n<robot name={quoteattr(robot_name)}>\n</robot>\n'
    try:
        root = ET.fromstring(existing)
    except ET.ParseError as exc:
        raise InputError(f"the existing SRDF is not valid XML: {exc}") from exc
    if root.tag != "robot":
        raise InputError(f"the existing SRDF's root element is <{root.tag}>, not <robot>")
    replaced: dict[str, int] = {}
    removed: list[tuple[int, int]] = []
    block = _BLOCK_RE.search(existing)
    if block is not None:
        removed.append(block.span())
        inner = ET.fromstring(f"<r>{_COMMENT_RE.sub('', block.group(0))}</r>")
        for el in inner.iter("disable_collisions"):
            why = el.get("reason") or ""
            replaced[why] = replaced.get(why, 0) + 1
    skip = [(m.start(), m.end()) for m in _COMMENT_RE.finditer(existing)] + list(removed)
    kept_pairs: set[frozenset[str]] = set()
    for m in _ENTRY_RE.finditer(existing):
        if any(lo <= m.start() < hi for lo, hi in skip):
            continue
        el = ET.fromstring(m.group(0).strip())
        why = el.get("reason") or ""
        if why.lower() in COMPUTED_REASONS:
            replaced[why] = replaced.get(why, 0) + 1
            removed.append(m.span())
        else:
            kept_pairs.add(frozenset((str(el.get("link1")), str(el.get("link2")))))
    new = [e for e in entries if frozenset(e[:2]) not in kept_pairs]
    indent = "    "
    lines = [f"{indent}{BLOCK_BEGIN}: {summary}. -->"]
    lines += [f"{indent}<disable_collisions link1={quoteattr(a)} link2={quoteattr(b)} reason={quoteattr(r)}/>"
              for a, b, r in new]
    lines.append(f"{indent}{BLOCK_END}\n")
    new_block = "\n".join(lines)
    if removed:  # the block goes where the first removed entry was
        removed.sort()
        parts, last = [], 0
        for k, (lo, hi) in enumerate(removed):
            parts.append(existing[last:lo])
            if k == 0:
                parts.append(new_block)
            last = hi
        parts.append(existing[last:])
        text = "".join(parts)
    else:
        end = existing.rfind("</robot>")
        if end < 0:  # <robot/> written as an empty element
            raise InputError("the existing SRDF has no </robot> closing tag to write the matrix before")
        head = existing[:end]
        head = head if head.endswith("\n") else head + "\n"
        text = head + new_block + existing[end:]
    out = ET.fromstring(text)
    kept: dict[str, int] = {}
    for el in out:
        if isinstance(el.tag, str):
            kept[el.tag] = kept.get(el.tag, 0) + 1
    kept["disable_collisions"] = kept.get("disable_collisions", 0) - len(new)
    before = [el.tag for el in root if el.tag != "disable_collisions"]
    after = [el.tag for el in out if el.tag != "disable_collisions"]
    assert before == after, "merging the self-collision matrix changed other SRDF elements"
    return SrdfMerge(text, kept, replaced, len(new))


# ---------------------------------------------------------------------------- the default group
#: Names of a group that plans an arm without its hand, after an ``<end_effector>``'s groups.
ARM_GROUP_NAMES = ("arm", "manipulator")


@dataclass(frozen=True)
class ArmGroup:
    """The SRDF group planned by default on a robot with a hand (:func:`default_arm_group`).

    Attributes:
        name: the group's name.
        joints: its joints, in SRDF order.
        hand_joints: the movable joints outside it (below its last joint), held unless asked.
    """

    name: str
    joints: tuple[str, ...]
    hand_joints: tuple[str, ...]


def _urdf_tree(urdf: Path) -> tuple[dict[str, tuple[str, str]], set[str]]:
    """joint -> (parent link, child link), and the movable non-mimic joints of a URDF."""
    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError):
        return {}, set()
    tree: dict[str, tuple[str, str]] = {}
    movable: set[str] = set()
    for j in root.iter("joint"):
        name, parent, child = j.get("name"), j.find("parent"), j.find("child")
        if not name or parent is None or child is None:
            continue
        tree[name] = (str(parent.get("link")), str(child.get("link")))
        if j.get("type") in ("revolute", "continuous", "prismatic") and j.find("mimic") is None:
            movable.add(name)
    return tree, movable


def _below(tree: Mapping[str, tuple[str, str]], joint: str, other: str) -> bool:
    """True when joint ``other`` lies in the subtree below joint ``joint``."""
    parent_of_link = {child: parent for parent, child in tree.values()}
    link = tree[other][0]
    target = tree[joint][1]
    while True:
        if link == target:
            return True
        if link not in parent_of_link:
            return False
        link = parent_of_link[link]


def default_arm_group(srdf: Path, urdf: Path) -> ArmGroup | None:
    """The group planned when none is named: the arm of a robot with a hand.

    Candidates, in order: the ``parent_group`` and then the ``group`` of each ``<end_effector>``,
    then a group named ``arm`` or ``manipulator``. The first candidate is taken when it plans some
    but not all of the movable joints and every movable joint outside it lies below every one of
    its joints (a hand at the arm's end: the Panda's finger, the Z1's gripper). A vehicle under an
    arm is not a hand, so the whole-body UVMS still plans every joint. ``None``: plan them all.
    """
    root = _root(srdf)
    tree, movable = _urdf_tree(urdf)
    candidates: list[str] = []
    for ee in root.findall("end_effector"):
        for key in ("parent_group", "group"):
            if ee.get(key):
                candidates.append(str(ee.get(key)))
    candidates += [g for g in ARM_GROUP_NAMES if g in group_names(srdf)]
    for name in dict.fromkeys(candidates):
        try:
            joints = read_group_joints(srdf, name)
        except InputError:
            continue
        group = tuple(j for j in joints or () if j in movable)
        hand = tuple(sorted(movable - set(group)))
        if not group or not hand:
            continue
        if all(_below(tree, g, h) for g in group for h in hand):
            return ArmGroup(name, group, hand)
    return None
