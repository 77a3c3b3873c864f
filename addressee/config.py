"""The project's Hydra config: its resolvers, and composing it outside `train.py` (CLIs, benchmarks, tests)."""

from __future__ import annotations

import re
import sys

from omegaconf import DictConfig, OmegaConf

from addressee.errors import AddresseeError, unknown_key
from addressee.paths import CONF_DIR, outputs_dir

# `${outputs_dir:}` in conf/: the project's outputs folder, wherever the command is run from.
OmegaConf.register_new_resolver("outputs_dir", lambda: str(outputs_dir()), replace=True)
# `${multirun_dir:${sweep.name}}`: where a multirun writes, under the outputs folder — one place for every sweep.
OmegaConf.register_new_resolver(
    "multirun_dir", lambda name: f"sweeps/{name}" if name not in (None, "", "None") else "multirun", replace=True
)


#: Override spellings of earlier versions → today's (old command lines and scripts keep working). `sweep`
#: used to have no default, so choosing one took `+sweep=`; it now defaults to null, where Hydra refuses
#: the `+`. The rest moved when stopping rules and checkpoints became config groups, the face transform
#: became the model's, and the 2023 fusions became parts (docs/training.md, "Renamed keys"): the
#: repetition is the merge's, every other fusion setting the temporal part's.
RENAMED: tuple[tuple[str, str], ...] = (
    ("+sweep=", "sweep="),
    ("data.image_size=", "input.image_size="),
    ("data.augment.", "input."),
    ("stopping.rule=", "callbacks/stopping="),
    ("stopping.patience=", "callbacks.stopping.patience="),
    ("checkpoint.test_weights=", "callbacks/checkpoint="),
    ("logger.experiment=", "logger.experiment_name="),
    ("fusion.params.pose_repeat=", "model.merge.pose_repeat="),
    ("fusion.params.", "model.temporal."),
)


def normalise_overrides(overrides: list[str]) -> list[str]:
    """Each override in today's spelling (see RENAMED); a renamed one is said on stderr."""
    out = []
    for override in overrides:
        for old, new in RENAMED:
            if override.startswith(old):
                renamed = new + override[len(old) :]
                if old != "+sweep=":  # both spellings of the sweep are current
                    print(f"note: {override} is now written {renamed}", file=sys.stderr)
                override = renamed
                break
        out.append(override)
    return out


def _hydra_compose(config_name: str, overrides: list[str], with_hydra: bool = False) -> DictConfig:
    """conf/<config_name>.yaml composed with `overrides` through Hydra's Compose API (Hydra's errors raised)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        return hydra_compose(config_name, overrides=overrides, return_hydra_config=with_hydra)


def compose(overrides: list[str] | None = None, config_name: str = "config") -> DictConfig:
    """The config `python train.py <overrides>` would run with (bad overrides → one-line error)."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        return _hydra_compose(config_name, normalise_overrides(list(overrides or [])))
    except (HydraException, OmegaConfBaseException) as err:
        raise AddresseeError("overrides", str(err).splitlines()[0]) from None


#: The Hydra config each command composes (conf/<name>.yaml).
CONFIG_NAMES = {"train": "config", "preprocess": "preprocess", "estimate": "estimate", "explain": "explain",
                "export": "export", "speakers": "speakers"}  # fmt: skip


def check_overrides(command: str, argv: list[str] | None = None) -> None:
    """Before `hydra.main` runs: an override of a key the config does not have (`trainer.precison=bf16`) is
    refused in one line naming the nearest known key, where Hydra would print several lines and exit 1.
    Left to Hydra: its flags (`--help`, `--cfg`, `-m`, …), sweeps (`fold=0,1`, `range(…)`) and syntax
    errors; each job of a multirun is still checked by its schema when it starts (addressee.schemas)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    argv = list(sys.argv[1:] if argv is None else argv)
    if any(arg.startswith("-") for arg in argv):
        return
    try:
        parsed = OverridesParser.create().parse_overrides(argv)
    except HydraException:
        return
    if any(override.is_sweep_override() for override in parsed):
        return
    key = _unknown_override(CONFIG_NAMES[command], argv)
    if key is not None:
        others = [arg for arg, override in zip(argv, parsed, strict=True)
                  if override.key_or_group != key and not override.key_or_group.startswith(f"{key}.")]  # fmt: skip
        raise unknown_key(key, command, _keys_beside(key, CONFIG_NAMES[command], others))


def _unknown_override(config_name: str, overrides: list[str]) -> str | None:
    """The key of the first override the config has no such key for, or None (composes, or fails otherwise)."""
    from hydra.errors import ConfigCompositionException

    try:
        _hydra_compose(config_name, overrides)
    except ConfigCompositionException as err:
        message = str(err)
        deleted = re.search(r"Could not delete from config\. '([^']+)' does not exist", message)
        if deleted:
            return deleted.group(1)
        if message.startswith("Could not override"):
            quoted = re.search(r"'([^']+)'", message)
            return getattr(err.__cause__, "full_key", None) or (quoted.group(1) if quoted else None)
    except Exception:  # noqa: BLE001  any other fault is Hydra's to report, when it composes for real
        return None
    return None


def _keys_beside(key: str, config_name: str, overrides: list[str]) -> list[str]:
    """The dotted keys beside `key` (same parent) in the config composed with the other overrides."""
    try:
        cfg = _hydra_compose(config_name, overrides, with_hydra=key.startswith("hydra."))
    except Exception:  # noqa: BLE001  another override is wrong too: no suggestion, Hydra reports it later
        return []
    parent = key.rpartition(".")[0]
    node = OmegaConf.select(cfg, parent) if parent else cfg
    if not isinstance(node, DictConfig):
        return []
    return [f"{parent}.{k}" if parent else str(k) for k in map(str, node.keys())]
