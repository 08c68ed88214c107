"""Typed Hydra config schemas of the robots, derived from their constructors' signatures.

:data:`ArmbandConfig` and :data:`TwoWheeledConfig` are dataclasses with one field per argument of
:class:`~sims.robots.Armband` / :class:`~sims.robots.TwoWheeled` (same name, type and default,
read with :mod:`inspect`; ``engine`` first) and ``_target_`` naming the class, so a new
constructor argument is a config key without a second copy here; the units and ranges are in the
constructors' docstrings, and their checks (:mod:`sims.robots.checks`) refuse a bad value when the
runner builds the robot. On import, and only if Hydra is installed, :func:`register` stores them in
Hydra's ConfigStore as ``schema/robot/armband`` and ``schema/robot/twowheeled`` (the robot classes
never import Hydra).
"""

from __future__ import annotations

import dataclasses
import inspect
import types
import typing
from typing import Any

from .armband import Armband
from .catalogue import Hexapod, Snake
from .model import ModelRobot
from .twowheeled import TwoWheeled

__all__ = ["ArmbandConfig", "TwoWheeledConfig", "ModelConfig", "SnakeConfig", "HexapodConfig", "schema_of", "register"]

#: The value types a structured config can hold; an argument of another type is typed ``Any``.
_PLAIN = (int, float, bool, str)


def _config_type(annotation: Any) -> Any:
    """``annotation`` if OmegaConf can type a node with it (a plain type or its Optional)."""
    if annotation in _PLAIN:
        return annotation
    args = typing.get_args(annotation)
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        rest = [a for a in args if a is not type(None)]
        if len(rest) == 1 and rest[0] in _PLAIN and len(args) == 2:
            return annotation
    return Any


def schema_of(cls: type, target: str) -> type:
    """A dataclass with ``_target_ = target`` and one field per argument of ``cls.__init__``
    (name, type, default; ``engine`` first).

    Raises:
        TypeError: If an argument has no default (a config must compose without it).
    """
    init = vars(cls)["__init__"]
    hints = typing.get_type_hints(init)
    params = [p for p in inspect.signature(init).parameters.values()
              if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    params.sort(key=lambda p: p.name != "engine")
    fields: list[Any] = [("_target_", str, dataclasses.field(default=target))]
    for p in params:
        if p.default is inspect.Parameter.empty:
            raise TypeError(f"{cls.__name__}({p.name}) has no default: a robot config needs one")
        fields.append((p.name, _config_type(hints.get(p.name, Any)), dataclasses.field(default=p.default)))
    schema = dataclasses.make_dataclass(f"{cls.__name__}Config", fields)
    schema.__module__ = __name__
    schema.__doc__ = f"Schema of ``conf/robot/{cls.__name__.lower()}.yaml``: the arguments of ``{target}``."
    return schema


ArmbandConfig = schema_of(Armband, "sims.robots.Armband")
TwoWheeledConfig = schema_of(TwoWheeled, "sims.robots.TwoWheeled")
ModelConfig = schema_of(ModelRobot, "sims.robots.ModelRobot")
SnakeConfig = schema_of(Snake, "sims.robots.catalogue.Snake")
HexapodConfig = schema_of(Hexapod, "sims.robots.catalogue.Hexapod")


def register() -> None:
    """Store the schemas in Hydra's ConfigStore under ``schema/robot`` (no-op without Hydra)."""
    try:
        from hydra.core.config_store import ConfigStore
    except ImportError:  # pragma: no cover - Hydra is a dependency of the runner only
        return
    cs = ConfigStore.instance()
    cs.store(group="schema/robot", name="armband", node=ArmbandConfig)
    cs.store(group="schema/robot", name="twowheeled", node=TwoWheeledConfig)
    cs.store(group="schema/robot", name="model", node=ModelConfig)
    cs.store(group="schema/robot", name="snake", node=SnakeConfig)
    cs.store(group="schema/robot", name="hexapod", node=HexapodConfig)


register()
