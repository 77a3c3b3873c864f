"""The project's Hydra config: its resolvers, and composing it outside `train.py` (CLIs, benchmarks, tests)."""

from __future__ import annotations

import sys

from omegaconf import DictConfig, OmegaConf

from addressee.errors import AddresseeError
from addressee.paths import CONF_DIR, outputs_dir

# `${outputs_dir:}` in conf/: the project's outputs folder, wherever the command is run from.
OmegaConf.register_new_resolver("outputs_dir", lambda: str(outputs_dir()), replace=True)
# `${multirun_dir:${sweep.name}}`: where a multirun writes, under the outputs folder — one place for every sweep.
OmegaConf.register_new_resolver(
    "multirun_dir", lambda name: f"sweeps/{name}" if name not in (None, "", "None") else "multirun", replace=True
)


#: Override spellings of earlier versions → today's (old command lines and scripts keep working). `sweep`
#: used to have no default, so choosing one took `+sweep=`; it now defaults to null, where Hydra refuses
#: the `+`. The rest moved when stopping rules and checkpoints became config groups and the face
#: transform became the model's (docs/training.md, "Renamed keys").
RENAMED: tuple[tuple[str, str], ...] = (
    ("+sweep=", "sweep="),
    ("data.image_size=", "input.image_size="),
    ("data.augment.", "input."),
    ("stopping.rule=", "callbacks/stopping="),
    ("stopping.patience=", "callbacks.stopping.patience="),
    ("checkpoint.test_weights=", "callbacks/checkpoint="),
    ("logger.experiment=", "logger.experiment_name="),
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


def compose(overrides: list[str] | None = None, config_name: str = "config") -> DictConfig:
    """The config `python train.py <overrides>` would run with (bad overrides → one-line error)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
            return hydra_compose(config_name, overrides=normalise_overrides(list(overrides or [])))
    except (HydraException, OmegaConfBaseException) as err:
        raise AddresseeError("overrides", str(err).splitlines()[0]) from None
