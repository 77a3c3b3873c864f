"""The project's Hydra config: its resolvers, and composing it outside `train.py` (CLIs, benchmarks, tests)."""

from __future__ import annotations

import os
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

    overrides = normalise_overrides(list(overrides or []))
    try:
        return _hydra_compose(config_name, overrides)
    except HydraException as err:
        command = next((c for c, name in CONFIG_NAMES.items() if name == config_name), config_name)
        raise composition_error(command, overrides, err) from None
    except OmegaConfBaseException as err:
        raise AddresseeError("overrides", str(err).splitlines()[0]) from None


#: The Hydra config each command composes (conf/<name>.yaml).
CONFIG_NAMES = {"train": "config", "preprocess": "preprocess", "estimate": "estimate", "explain": "explain",
                "export": "export", "speakers": "speakers"}  # fmt: skip


def one_line_errors(command: str) -> None:
    """Before a command's `hydra.main` runs: a config that does not compose is refused in one line and exit 2,
    where Hydra would print several lines and exit 1 — an unknown key (`trainer.precison=bf16`, with the
    nearest known key), an unknown group option (`fusion=bogus`, with the options), a group the config does
    not have. Hydra composes the config once, as always: its own composition is wrapped (Hydra has no hook
    for this; `run_and_report` is where its entry point reports every failure), and only a failure composes
    again, to find the keys beside the wrong one. `HYDRA_FULL_ERROR=1` keeps Hydra's own report."""
    import hydra._internal.utils as hydra_utils

    report = hydra_utils.run_and_report
    if getattr(report, "one_line", False):
        return

    def run_and_report(func):
        def composed_or_refused():
            from hydra.errors import ConfigCompositionException

            try:
                return func()
            except ConfigCompositionException as err:
                if os.environ.get("HYDRA_FULL_ERROR") == "1":
                    raise
                from hydra.core.global_hydra import GlobalHydra

                GlobalHydra.instance().clear()  # Hydra's own composition is over: compose anew for the keys beside
                print(f"error: {composition_error(command, sys.argv[1:], err)}", file=sys.stderr)
                sys.exit(2)

        return report(composed_or_refused)

    run_and_report.one_line = True  # type: ignore[attr-defined]
    hydra_utils.run_and_report = run_and_report


def composition_error(command: str, argv: list[str], err: Exception) -> AddresseeError:
    """Hydra's composition error for the overrides `argv` of `command` → the one line the user sees."""
    from hydra.errors import MissingConfigException

    message = str(err)
    if isinstance(err, MissingConfigException) and err.options and err.missing_cfg_file:
        group, _, option = err.missing_cfg_file.rpartition("/")
        choices = ", ".join(err.options)
        return AddresseeError(f"{group}={option}", f"is not an option of {group}; expected one of {choices}")
    absent = re.match(r"Could not override '([^']+)'\. No match in the defaults list", message)
    if absent:
        return AddresseeError(
            absent.group(1), "is not a group of this config: another choice made (such as model=) leaves it out"
        )
    key = _unknown_key(err)
    if key is not None:
        others = [arg for arg in argv if not arg.lstrip("+~").startswith((f"{key}=", f"{key}."))]
        return unknown_key(key, command, _keys_beside(key, CONFIG_NAMES[command], others))
    return AddresseeError("overrides", message.strip().splitlines()[0])


def _unknown_key(err: Exception) -> str | None:
    """The key of an override the config has no such key for, from Hydra's composition error."""
    message = str(err)
    deleted = re.search(r"Could not delete from config\. '([^']+)' does not exist", message)
    if deleted:
        return deleted.group(1)
    if message.startswith("Could not override"):
        quoted = re.search(r"'([^']+)'", message)
        return getattr(err.__cause__, "full_key", None) or (quoted.group(1) if quoted else None)
    return None


def _keys_beside(key: str, config_name: str, overrides: list[str]) -> list[str]:
    """The dotted keys beside `key` (same parent) in the config composed with the other overrides."""
    try:
        cfg = _hydra_compose(
            config_name, [o for o in overrides if not o.startswith("-")], with_hydra=key.startswith("hydra.")
        )
    except Exception:  # noqa: BLE001  another override is wrong too: no suggestion
        return []
    parent = key.rpartition(".")[0]
    node = OmegaConf.select(cfg, parent) if parent else cfg
    if not isinstance(node, DictConfig):
        return []
    return [f"{parent}.{k}" if parent else str(k) for k in map(str, node.keys())]
