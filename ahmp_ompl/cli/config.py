"""Planning configuration files (``--config FILE``), in the spirit of MoveIt's
``ompl_planning.yaml``: the robot, scene, SRDF, planner, store and AHMP options a team checks
into its own repository, so that ``ahmp plan``, ``ahmp roadmap build``, ``ahmp view`` and
``ahmp bench`` (``--config FILE.yaml``; its ``bench:`` key names the protocol) use one set-up.

Precedence: a flag on the command line beats the file, which beats the built-in default.
Relative paths in the file are relative to the file's folder. Keys the file may hold are the
long options of the commands that read it (``time``, ``planner``, ``store``...; ``-`` or ``_``
alike) and an ``ahmp:`` mapping of :class:`~ahmp_ompl.ahmp.options.AHMPOptions` fields (every
field a user may set, validated by the options class itself). A key only another of those
commands knows is ignored (listed at ``-v``); a file's setting that needs another option waits
for it (``mode``/``accel`` apply when a trajectory is asked for, ``store``/``tau`` with
``--planner ahmp``). Numbers and lists are given to string options as the command line writes
them (``accel: 3.0``, ``jerk: [20, 20]``). Anything else is an error naming the known keys.
See ``docs/guide.md`` for an example.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError, OptionsError

if TYPE_CHECKING:  # the parser imports this module; the planner loads when a file is read
    from ..planner import AHMPOptions

logger = logging.getLogger(__name__)

#: Keys whose values are file or folder paths (made absolute against the file's folder).
PATH_KEYS = frozenset({"robot", "scene", "srdf", "store", "goals", "evidence_file", "trajectory", "json",
                       "package_dir", "map", "plot", "rosbag"})
#: Keys written as comma-separated lists on the command line (a YAML list is joined).
LIST_KEYS = frozenset({"joints", "clearance_links"})
#: Keys written as ``K=V,..`` on the command line (a YAML mapping is joined).
MAPPING_KEYS = frozenset({"hold", "evidence"})
#: Options the command line owns (they describe one run, not a set-up).
NOT_IN_FILE = frozenset({"config", "verbose", "help", "func", "paths", "command", "roadmap_command"})
#: The key naming ``ahmp bench``'s protocol (``bench: smoke``): bench's ``--config`` takes a
#: protocol name or this file, so the file names the protocol under its own key.
BENCH_KEY = "bench"
#: Suffixes of a configuration file where a command's ``--config`` also takes a name (``ahmp bench``).
TEAM_FILE_SUFFIXES = (".yaml", ".yml")
#: AHMPOptions fields a file may not set (objects, not settings).
AHMP_NOT_IN_FILE = frozenset({"roadmap", "store", "clearance_links"})
#: AHMPOptions fields the command always sets from its own options: the file gives those keys.
AHMP_FROM_COMMAND = {"max_samples": "samples", "seed": "seed", "use_hms": "no-hms (true/false)"}


@dataclass(frozen=True)
class PlanningConfig:
    """A parsed configuration file.

    Attributes:
        path: the file.
        defaults: values for the command's argparse destinations (already in command-line form).
        ahmp: :class:`AHMPOptions` fields to set (validated against the options class).
    """

    path: Path
    defaults: Mapping[str, Any] = field(default_factory=dict)
    ahmp: Mapping[str, Any] = field(default_factory=dict)

    def ahmp_options(self, base: AHMPOptions) -> AHMPOptions:
        """``base`` with the file's ``ahmp:`` fields (flags already in ``base`` were given on the
        command line and win: see :func:`apply_config`)."""
        return dataclasses.replace(base, **dict(self.ahmp)) if self.ahmp else base


def _dest(key: str) -> str:
    return str(key).strip().lstrip("-").replace("-", "_")


def _join_list(key: str, value: Any, where: Path) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, Sequence):
        return ",".join(str(v) for v in value)
    raise InputError(f"config {where}: '{key}' must be a list or a comma-separated string, got {value!r}")


def _join_mapping(key: str, value: Any, where: Path) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, Mapping):
        return ",".join(f"{k}={v}" for k, v in value.items())
    raise InputError(f"config {where}: '{key}' must be a mapping or 'K=V,..', got {value!r}")


def _text(value: Any) -> str:
    """A YAML scalar or list as the command line writes it (``3.0`` -> ``"3.0"``, ``[1, 2]`` -> ``"1,2"``)."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, list | tuple):
        return ",".join(_text(v) for v in value)
    return str(value)


def _absolute(value: Any, folder: Path) -> Any:
    if isinstance(value, list):
        return [_absolute(v, folder) for v in value]
    text = str(value)
    if text in ("-", "none") or "://" in text:
        return text
    p = Path(text).expanduser()
    return str(p if p.is_absolute() else (folder / p).resolve())


def _ahmp_fields() -> dict[str, dataclasses.Field[Any]]:
    from ..planner import AHMPOptions

    return {f.name: f for f in dataclasses.fields(AHMPOptions) if f.name not in AHMP_NOT_IN_FILE}


#: The parsers of the commands that read configuration files (their keys may share one file).
_CONFIG_PARSERS: list[argparse.ArgumentParser] = []


def _file_actions(parser: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {a.dest: a for a in parser._actions if a.dest not in NOT_IN_FILE and a.option_strings}


def load_config(path: str | Path, parser: argparse.ArgumentParser) -> PlanningConfig:
    """Read and check a configuration file against ``parser`` (the command's own parser).

    Raises:
        InputError: the file cannot be read, is not a YAML mapping, names an option no
            config-reading command has, or gives a value of the wrong form.
        OptionsError: an ``ahmp:`` value is refused by :class:`AHMPOptions`.
    """
    import yaml

    where = Path(path)
    try:
        data = yaml.safe_load(where.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise InputError(f"cannot read config {where}: {exc}") from exc
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise InputError(f"config {where}: expected a mapping of option names to values, got {type(data).__name__}")
    actions = _file_actions(parser)
    shared = {dest for p in _CONFIG_PARSERS for dest in _file_actions(p)}  # another command's key
    folder = where.resolve().parent
    defaults: dict[str, Any] = {}
    ahmp: dict[str, Any] = {}
    unused: list[str] = []
    for raw_key, value in data.items():
        key = _dest(raw_key)
        if key == "ahmp":
            if not isinstance(value, Mapping):
                raise InputError(f"config {where}: 'ahmp' must be a mapping of AHMPOptions fields")
            known = _ahmp_fields()
            for name, v in value.items():
                if _dest(name) in AHMP_FROM_COMMAND:
                    raise InputError(f"config {where}: give ahmp.{name} as the top-level key "
                                     f"'{AHMP_FROM_COMMAND[_dest(name)]}'")
                if _dest(name) not in known:
                    raise InputError(f"config {where}: unknown AHMP option {name!r}; known: {', '.join(sorted(known))}")
                ahmp[_dest(name)] = tuple(v) if isinstance(v, list) else v
            continue
        if key == BENCH_KEY:
            if parser.prog.endswith(" bench"):
                defaults["config"] = str(value)
            else:
                unused.append(str(raw_key))
            continue
        if key not in actions and key in shared:
            unused.append(str(raw_key))  # one file serves every command that reads it (plan's 'time' in view)
            continue
        if key not in actions:
            known_keys = sorted({*actions, *shared, "ahmp", BENCH_KEY})
            raise InputError(f"config {where}: unknown option {raw_key!r} for this command; known: "
                             f"{', '.join(known_keys)}")
        action = actions[key]
        convert = action.type if callable(action.type) else None
        if key in LIST_KEYS:
            value = _join_list(key, value, where)
        elif key in MAPPING_KEYS:
            value = _join_mapping(key, value, where)
        if key in PATH_KEYS and value is not None:
            value = _absolute(value, folder)
        if isinstance(action, argparse._AppendAction):
            items = value if isinstance(value, list) else [value]
            value = [_join_list(key, v, where) if isinstance(v, list) else v for v in items]
            value = [convert(v) if convert is not None and isinstance(v, str) else v for v in value]
        elif isinstance(action, argparse._StoreTrueAction | argparse._StoreFalseAction):
            if not isinstance(value, bool):
                raise InputError(f"config {where}: '{raw_key}' is a switch: true or false, got {value!r}")
        elif convert is not None and value is not None:
            try:
                value = convert(value if not isinstance(value, bool) else str(value))
            except (TypeError, ValueError) as exc:
                raise InputError(f"config {where}: '{raw_key}': {exc}") from exc
        elif value is not None and not isinstance(value, str):
            value = _text(value)  # a string option (e.g. --accel 3 or 1,2,3): the text the command line gives
        if action.choices is not None and value not in action.choices:
            raise InputError(f"config {where}: '{raw_key}' must be one of {', '.join(map(str, action.choices))}, "
                             f"got {value!r}")
        defaults[key] = value
    if ahmp:
        from ..planner import AHMPOptions

        try:
            AHMPOptions(**ahmp)
        except TypeError as exc:
            raise OptionsError(f"config {where}: 'ahmp': {exc}") from exc
        except OptionsError as exc:
            raise OptionsError(f"config {where}: 'ahmp': {exc}") from exc
    if unused:
        logger.info("config %s: not used by `%s`: %s", where, parser.prog, ", ".join(unused))
    return PlanningConfig(where, defaults, ahmp)


def _given_on_command_line(argv: Sequence[str], parser: argparse.ArgumentParser) -> set[str]:
    """Destinations whose flag appears in ``argv`` (``--flag value`` or ``--flag=value``)."""
    tokens = [t.split("=", 1)[0] for t in argv if t.startswith("-")]
    return {a.dest for a in parser._actions for o in a.option_strings if o in tokens}


def register_config_keys(p: argparse.ArgumentParser) -> None:
    """Make ``p``'s long options valid keys of every command's file (``ahmp bench``: it reads the
    file through its own ``--config NAME|FILE``)."""
    _CONFIG_PARSERS[:] = [q for q in _CONFIG_PARSERS if q.prog != p.prog] + [p]


def config_parser(prog_suffix: str) -> argparse.ArgumentParser:
    """The registered parser whose ``prog`` ends with ``prog_suffix`` (e.g. ``" bench"``)."""
    return next(p for p in _CONFIG_PARSERS if p.prog.endswith(prog_suffix))


def add_config_arg(p: argparse.ArgumentParser) -> None:
    """``--config FILE`` on a command that reads planning configuration files."""
    p.add_argument("--config", metavar="FILE", help="planning configuration (YAML: the command's options and an "
                   "'ahmp:' mapping of AHMPOptions fields; flags given here win; docs/guide.md)")
    p.set_defaults(config_parser=p)
    register_config_keys(p)


def apply_config(argv: Sequence[str] | None, parser: argparse.ArgumentParser,
                 args: argparse.Namespace) -> argparse.Namespace:
    """Re-parse ``argv`` with the file named by ``--config`` as the command's defaults (so a flag
    on the command line wins) and attach the parsed file as ``args.planning_config``."""
    path = getattr(args, "config", None)
    if not path:
        args.planning_config = None
        return args
    sub: argparse.ArgumentParser = args.config_parser
    config = load_config(path, sub)
    sub.set_defaults(**dict(config.defaults))
    required = [a for a in sub._actions if a.required and a.dest in config.defaults]
    for action in required:  # the file satisfies a required option
        action.required = False
    again = parser.parse_args(sys.argv[1:] if argv is None else argv)
    again.planning_config = config
    # what the file set and the command line did not: settings that wait for the run that uses
    # them (the file's --accel without --trajectory, its --store with an OMPL planner)
    given = _given_on_command_line(list(sys.argv[1:] if argv is None else argv), sub)
    again.config_keys = frozenset(config.defaults) - given
    return again


def read_team_file(args: argparse.Namespace, argv_given: Sequence[str], parser: argparse.ArgumentParser) -> None:
    """Apply a team file to a command that reads it itself (``ahmp bench --config FILE``): the
    file's values for the options not given in ``argv_given`` are set on ``args``."""
    config = load_config(args.config, parser)
    given = _given_on_command_line(list(argv_given), parser)
    for dest, value in config.defaults.items():
        if dest == "config" or dest not in given:
            setattr(args, dest, value)
    args.planning_config = config
    args.config_keys = frozenset(config.defaults) - given


__all__ = ["BENCH_KEY", "TEAM_FILE_SUFFIXES", "PlanningConfig", "add_config_arg", "apply_config", "config_parser", "load_config",
           "read_team_file", "register_config_keys"]
