"""The project's Hydra config: its resolvers, and composing it outside `train.py` (CLIs, benchmarks, tests)."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from addressee.errors import AddresseeError
from addressee.paths import CONF_DIR, outputs_dir

# `${outputs_dir:}` in conf/: the project's outputs folder, wherever the command is run from.
OmegaConf.register_new_resolver("outputs_dir", lambda: str(outputs_dir()), replace=True)
# `${multirun_dir:${sweep.name}}`: where a multirun writes, under the outputs folder — one place for every sweep.
OmegaConf.register_new_resolver(
    "multirun_dir", lambda name: f"sweeps/{name}" if name not in (None, "", "None") else "multirun", replace=True
)


#: Groups that used to have no default, so that choosing one took `+group=option`; they now default to
#: null, where Hydra refuses the `+`. Old command lines keep working: the `+` is dropped.
OPTIONAL_GROUPS = ("sweep",)


def normalise_overrides(overrides: list[str]) -> list[str]:
    """`+sweep=exp1` → `sweep=exp1` (see OPTIONAL_GROUPS); every other override as it is."""
    return [o[1:] if o.startswith(tuple(f"+{g}=" for g in OPTIONAL_GROUPS)) else o for o in overrides]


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
