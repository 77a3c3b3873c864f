"""Every command's config checked by a typed schema before anything runs (docs/configuration.md).

`check(command, cfg)` validates the composed config (a DictConfig, resolved; or a plain dict) with the
command's pydantic model and turns the first problem into one `AddresseeError` naming the key's dotted
path: `threads: must be a whole number ≥ 1 or null, not 'abc'`; an unknown key gets the nearest known
one, `trainer.precison: is not a key of train; did you mean trainer.precision?`. The schemas state types
and ranges only: every default is stated once, in conf/ (a key missing there is refused here)."""

from __future__ import annotations

from typing import Any, cast

from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException
from pydantic import BaseModel, ValidationError

from addressee.errors import AddresseeError, first_line, unknown_key
from addressee.schemas.fields import ERROR, Variants, describe, keys, shown
from addressee.schemas.preprocess import Preprocess
from addressee.schemas.report import Report
from addressee.schemas.serving import Estimate, Explain, Export
from addressee.schemas.speech import FindSpeakers
from addressee.schemas.train import Train

#: Each command's schema, by the name its messages use.
COMMANDS: dict[str, type[BaseModel]] = {
    "train": Train,
    "preprocess": Preprocess,
    "estimate": Estimate,
    "explain": Explain,
    "export": Export,
    "report": Report,
    "speakers": FindSpeakers,
}
#: What Hydra writes for a key that has no default and must be given (`run: ???`).
REQUIRED = "???"


def check(command: str, cfg: DictConfig | dict) -> None:
    """Refuse `cfg` in one line (AddresseeError) unless every key is known, given and of the right kind."""
    data = as_data(cfg)
    for key, value in flat(data):
        if value == REQUIRED:
            raise AddresseeError(key, f"is required: give it on the command line ({key}=…)")
    try:
        COMMANDS[command].model_validate(data)
    except ValidationError as err:
        raise refusal(command, dict(err.errors()[0]), data) from None


def check_block(schema: type[BaseModel], data: dict, prefix: str) -> None:
    """One block of a config checked by its schema where no command composed it (a Python caller's
    settings): the first problem refused in one line naming `<prefix>.<key>`, as `check` would."""
    try:
        schema.model_validate(data)
    except ValidationError as err:
        inner = refusal(prefix, dict(err.errors()[0]), data, schema)
        raise AddresseeError(f"{prefix}.{inner.where}" if inner.where else prefix, inner.problem) from None


def as_data(cfg: DictConfig | dict) -> dict:
    """The config as plain, resolved data (the Hydra section left out); a broken interpolation → one line."""
    if not isinstance(cfg, DictConfig | ListConfig):
        return dict(cfg)
    try:
        data = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True))
    except OmegaConfBaseException as err:
        raise AddresseeError(getattr(err, "full_key", None) or "config", first_line(err)) from None
    data.pop("hydra", None)
    return data


def flat(data: Any, prefix: str = "") -> list[tuple[str, Any]]:
    """(dotted key, value) of every leaf."""
    if not isinstance(data, dict) or not data:
        return [(prefix, data)] if prefix else []
    return [leaf for key, value in data.items() for leaf in flat(value, f"{prefix}.{key}" if prefix else str(key))]


def refusal(command: str, error: dict, data: dict, schema: type[BaseModel] | None = None) -> AddresseeError:
    """pydantic's error → the one line the user sees. `schema`: the block's, when not the command's."""
    loc, kind = tuple(error["loc"]), error["type"]
    key = dotted(loc, data, missing=kind in ("missing", "extra_forbidden"))
    if kind == ERROR:
        extra = error["ctx"].get("key")
        return AddresseeError(f"{key}.{extra}" if key and extra else key or extra, error["ctx"]["problem"])
    if kind == "missing":
        return AddresseeError(key, f"is missing: {command} needs it (its default belongs in conf/)")
    if kind == "extra_forbidden":
        parent = key.rpartition(".")[0]
        known = [f"{parent}.{k}" if parent else k for k in keys(block_at(schema or COMMANDS[command], loc[:-1]))]
        return unknown_key(key, command, known)
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return AddresseeError(key, f"must be a block of keys, not {shown(error['input'])}")
    message = str(error["msg"])
    return AddresseeError(key, f"{message[:1].lower()}{message[1:]}, not {shown(error.get('input'))}")


def dotted(loc: tuple, data: dict, missing: bool) -> str:
    """The dotted key of an error's location: the parts that are keys of `data` (pydantic adds the names of
    union members, which are not), and the last part when it names a key absent from `data`."""
    parts, node = [], data
    for i, part in enumerate(loc):
        if isinstance(node, dict) and part in node:
            parts.append(str(part))
            node = node[part]
        elif missing and i == len(loc) - 1:
            parts.append(str(part))
    return ".".join(parts)


def block_at(model: type[BaseModel], loc: tuple) -> type[BaseModel]:
    """The schema of the block at `loc` (its variant where `loc` names one)."""
    node: Any = model
    for part in loc:
        if isinstance(node, Variants):
            node = node.members.get(part, node.unknown)
        else:
            node = describe(node, part)
    return node.unknown if isinstance(node, Variants) else node


__all__ = ["COMMANDS", "check", "check_block"]
