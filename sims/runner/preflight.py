"""The command line of ``gso-run`` checked before Hydra runs it: every bad input is one line.

Hydra reports a malformed override, an unknown key given without ``+``, an unknown group option
and a value of the wrong type in several lines of its own (with hints such as ``+key=...`` and
its config search path), and the messages of :func:`sims.runner.config.validate`, raised in
the job, come after its ``Error executing job with overrides: [...]`` line. :func:`check_command_line`
parses and composes the overrides itself, as Hydra will, and raises a one-line
:class:`~sims.runner.config.ConfigError` naming the key and the allowed values (the valid keys of
its group, the group's options, the value's type or range) before anything is written. With
``-m`` each value of each sweep is composed and validated (the other sweeps at their first value).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException, MissingConfigException, OverrideParseException
from omegaconf import DictConfig, ListConfig, Node, OmegaConf
from omegaconf.errors import OmegaConfBaseException
from omegaconf.nodes import AnyNode, BooleanNode, EnumNode, FloatNode, IntegerNode, StringNode

from .config import ConfigError, check_overrides, validate

__all__ = ["check_command_line", "expand_shorthands", "MAX_COMPOSITIONS"]

#: Command-line shorthands of ``gso-run``: ``live=true`` is ``live.enabled=true``.
SHORTHANDS = {"live": "live.enabled"}

#: Sweep values composed at most (each takes a few tenths of a second); the rest are checked in
#: their jobs.
MAX_COMPOSITIONS = 24

_HELP_FLAGS = ("help", "hydra_help", "info", "shell_completion", "experimental_rerun")
_OWN_CONFIG = ("config_path", "config_name", "config_dir")


def check_command_line(argv: Sequence[str], conf_dir: Path, config_name: str = "config") -> None:
    """Refuse ``argv`` (``sys.argv[1:]`` of ``gso-run``) if Hydra or :func:`validate` would.

    Help, ``--info``, shell completion and a config of the user's own (``-cp``/``-cn``/``-cd``)
    are left to Hydra.

    Raises:
        ConfigError: One line naming the first bad key and its allowed values.
    """
    from hydra._internal.utils import get_args_parser
    from hydra.core.override_parser.overrides_parser import OverridesParser

    args = get_args_parser().parse_args(list(argv))  # a bad flag: argparse's usage, as Hydra's
    if any(getattr(args, f, None) for f in _HELP_FLAGS + _OWN_CONFIG):
        return
    parser = OverridesParser.create()
    parsed = []
    for text in args.overrides:
        try:
            parsed.extend(parser.parse_overrides([text]))
        except OverrideParseException:
            raise _unparsable(text, conf_dir, config_name) from None
    runs = _combinations(parsed, bool(args.multirun))
    task = [str(o.input_line) for o in parsed if not o.key_or_group.startswith("hydra")]
    with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3", job_name="gso-run"):
        for overrides in runs[:MAX_COMPOSITIONS]:
            cfg = _compose(config_name, overrides)
            validate(cfg)
            check_overrides(cfg, task)


def expand_shorthands(argv: Sequence[str]) -> list[str]:
    """``argv`` with the :data:`SHORTHANDS` written out (``live=true`` -> ``live.enabled=true``,
    ``live=true,false`` too); every other argument as it is."""
    out = []
    for a in argv:
        key, eq, value = a.partition("=")
        if eq and key in SHORTHANDS and not value.startswith("{"):
            a = f"{SHORTHANDS[key]}={value}"
        out.append(a)
    return out


def _combinations(parsed: list[Any], multirun: bool) -> list[list[str]]:
    """The override lists to compose: one, or with ``-m`` each sweep value once."""
    plain, sweeps = [], []
    for o in parsed:
        if not o.is_sweep_override():
            plain.append(o.input_line)
            continue
        if not multirun:
            raise ConfigError(f"gso-run: {o.input_line} is a sweep: add -m (--multirun) to run "
                              f"each value, or give a list as {o.key_or_group}=[a,b]")
        try:
            values = list(o.sweep_string_iterator())
        except Exception:  # interval() and other sweeps of a sweeper plugin: left to the sweeper
            continue
        prefix = o.input_line.split("=", 1)[0]
        sweeps.append([f"{prefix}={v}" for v in values])
    first = [s[0] for s in sweeps if s]
    runs = [plain + first]
    for i, values in enumerate(sweeps):
        for v in values[1:]:
            runs.append(plain + first[:i] + [v] + first[i + 1:])
    return runs


def _compose(config_name: str, overrides: list[str]) -> DictConfig:
    try:
        return compose(config_name=config_name, overrides=overrides, return_hydra_config=True)
    except MissingConfigException as e:
        raise _unknown_option(e) from None
    except ConfigCompositionException as e:
        cause = e.__cause__
        key = getattr(cause, "full_key", None)
        if isinstance(cause, (KeyError, AttributeError)) and key:  # ConfigKeyError/AttributeError
            raise _unknown_key(str(key), overrides, config_name) from None
        if isinstance(cause, OmegaConfBaseException) and key:  # a value of the wrong type
            key = re.sub(r"(\[\d+\])+$", "", str(key))
            merging = re.match(r"Error merging override [^=]+=(.*)", str(e))
            value = merging.group(1) if merging else _value_given(key, overrides)
            raise ConfigError(f"gso-run: invalid value {key}={value}; allowed: "
                              f"{_allowed(key, overrides, config_name)}") from None
        raise ConfigError(f"gso-run: {_one_line(str(e))}") from None
    except OmegaConfBaseException as e:
        raise ConfigError(f"gso-run: {_one_line(str(e))}") from None


def _unknown_option(e: MissingConfigException) -> ConfigError:
    """``robot=armbandd``: the group's options (its YAML files) instead of the search path."""
    missing = str(e.missing_cfg_file or "")
    group, _, option = missing.rpartition("/")
    if not group or e.options is None:
        return ConfigError(f"gso-run: {_one_line(str(e))}")
    return ConfigError(f"gso-run: unknown option {group}={option}; options of {group}: "
                       f"{', '.join(sorted(e.options))}")


def _unknown_key(key: str, overrides: list[str], config_name: str) -> ConfigError:
    """``guidance.gama=0.01`` (without ``+``): the valid keys at its level, as
    :func:`~sims.runner.config.check_keys` names them for ``+guidance.gama``."""
    parent = key.rpartition(".")[0]
    cfg = _base(key, overrides, config_name)
    node = _node(cfg, parent) if parent else cfg
    keys = [str(k) for k in node if k not in ("_target_", "hydra")] if isinstance(node, DictConfig) else []
    return ConfigError(f"gso-run: unknown key {key}; valid keys at {parent or 'the top level'}: "
                       f"{', '.join(keys)}")


def _base(key: str, overrides: list[str], config_name: str) -> DictConfig:
    """The config composed without the overrides of ``key``, to read its neighbours and its
    type from (the bare config if that fails too)."""
    rest = [o for o in overrides if _key_of(o) != key]
    for attempt in (rest, []):
        try:
            return compose(config_name=config_name, overrides=attempt, return_hydra_config=False)
        except (ConfigCompositionException, OmegaConfBaseException):
            continue
    return OmegaConf.create()


def _key_of(override: str) -> str:
    return override.split("=", 1)[0].lstrip("+~")


def _value_given(key: str, overrides: list[str]) -> str:
    for o in reversed(overrides):
        if _key_of(o) == key:
            return o.split("=", 1)[1] if "=" in o else ""
    return "?"


def _node(cfg: DictConfig, key: str) -> Any:
    node: Any = cfg
    for part in key.split("."):
        if not isinstance(node, DictConfig) or part not in node:
            return None
        node = node._get_node(part)
    return node


def _allowed(key: str, overrides: list[str], config_name: str) -> str:
    """The allowed values of ``key`` as its schema types them."""
    node = _node(_base(key, overrides, config_name), key)
    return _type_text(node) if node is not None else "a value of the key's type"


def _type_text(node: Node) -> str:
    optional = " or null" if node._is_optional() else ""
    if isinstance(node, ListConfig):
        element = node._metadata.element_type
        what = {int: "integers", float: "numbers", bool: "true/false values", str: "strings"}
        return f"a list [a,b,...] of {what.get(element, 'values')}{optional}"
    if isinstance(node, DictConfig):
        return f"a group of keys ({', '.join(map(str, node))}){optional}"
    for kind, text in ((BooleanNode, "true or false"), (IntegerNode, "an integer"),
                       (FloatNode, "a number"), (StringNode, "a string")):
        if isinstance(node, kind):
            return text + optional
    if isinstance(node, EnumNode):
        return " or ".join(m.name for m in node.enum_type) + optional
    if isinstance(node, AnyNode):
        return "a number, string, true/false, null or a list [a,b,...]"
    return "a value of the key's type"


def _unparsable(text: str, conf_dir: Path, config_name: str) -> ConfigError:
    """An override Hydra's grammar cannot read: its key and what its schema allows."""
    key, eq, value = text.partition("=")
    key = key.lstrip("+~")
    if not eq or not re.fullmatch(r"[\w./@-]+", key):
        return ConfigError(f"gso-run: cannot read the argument {text!r}; allowed: key=value "
                           "(e.g. guidance.gamma=0.003, guidance.gammas=[0,0.003], robot=twowheeled)")
    with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3", job_name="gso-run"):
        node = _node(_base(key, [], config_name), key)
    allowed = _type_text(node) if node is not None else "a value in Hydra's override grammar"
    return ConfigError(f"gso-run: invalid value {key}={value}; allowed: {allowed} "
                       "(lists as [a,b], strings with spaces or commas in quotes)")


def _one_line(text: str) -> str:
    """Hydra's message on one line: its first paragraph, lines joined with '; '."""
    first = text.strip().split("\n\n", 1)[0]
    return "; ".join(line.strip() for line in first.splitlines() if line.strip())
