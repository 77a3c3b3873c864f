"""Composing the project's Hydra config outside `train.py` (CLIs, benchmarks, tests)."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from addressee.errors import AddresseeError
from addressee.paths import CONF_DIR, outputs_dir

# `${outputs_dir:}` in conf/: the project's outputs folder, wherever the command is run from.
OmegaConf.register_new_resolver("outputs_dir", lambda: str(outputs_dir()), replace=True)


def compose(overrides: list[str] | None = None, config_name: str = "config") -> DictConfig:
    """The config `python train.py <overrides>` would run with (bad overrides → one-line error)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    try:
        with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
            return hydra_compose(config_name, overrides=list(overrides or []))
    except (HydraException, OmegaConfBaseException) as err:
        raise AddresseeError("overrides", str(err).splitlines()[0]) from None


def datamodule_kwargs(data: DictConfig) -> dict:
    """The `data` group as keyword arguments of `AddresseeDataModule` (resolved, without `_target_`)."""
    from omegaconf import OmegaConf

    kwargs = OmegaConf.to_container(data, resolve=True)
    kwargs.pop("_target_", None)
    return kwargs
