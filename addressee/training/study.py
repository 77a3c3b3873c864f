"""An Optuna study behind `sweep=optuna`: its storage, its search space, and the pieces of the sweeper's
loop (hydra_plugins/addressee_optuna_sweeper) that ask for trials and tell Optuna how each ended
(docs/sweeps.md, "Optuna").

The study lives in a storage (an SQLite file under the sweep's folder unless `hydra.sweeper.storage`
names another: any Optuna RDB URL, or a journal file), so that
- re-running the command resumes it: `n_trials` is the number of finished or pruned trials the study
  should hold, and only the missing ones run;
- two sweeps started at once (two processes, SLURM jobs) add trials to one study: asking for a trial
  happens under a lock beside a local storage file, so neither runs a trial too many;
- a trial whose sweep process died (killed, out of time) is marked failed when a sweep next starts and
  its place is taken by a new one: the process that runs a trial stamps it every `HEARTBEAT_S`.

The sampler is seeded anew for every trial with `seed + trial number`: a sweep gives the same trials every
time, and a resumed or parallel one does not draw the trials it already has again.
"""

from __future__ import annotations

import math
import os
import socket
import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any, cast

import numpy as np

from addressee.errors import AddresseeError
from addressee.files import locked

HEARTBEAT_S = 10.0  # how often a running trial's process stamps it
STALE_S = 60.0  # a RUNNING trial unstamped this long (or whose process on this host is gone) is marked failed
OWNER_ATTR = "addressee.owner"  # "host:pid" of the sweep process that runs the trial
HEARTBEAT_ATTR = "addressee.heartbeat"  # the last stamp, seconds since the epoch
RDB_SCHEMES = ("sqlite", "postgresql", "mysql", "oracle", "mssql")


def location(config: Any) -> tuple[str, str]:
    """A sweep's study: its storage URL (`hydra.sweeper.storage`; by default an SQLite file in the folder
    that holds every invocation of the sweep, outputs/sweeps/<name>/optuna.db) and its name
    (`hydra.sweeper.study_name`; by default the sweep's name)."""
    sweeper, sweep_dir = config.hydra.sweeper, Path(config.hydra.sweep.dir)
    folder = sweep_dir.parent if config.sweep.name else sweep_dir  # a named sweep's folder: one per invocation
    url = sweeper.get("storage") or f"sqlite:///{folder.resolve() / 'optuna.db'}"
    return str(url), str(sweeper.get("study_name") or config.sweep.name or "addressee")


def storage_file(url: str) -> Path | None:
    """The local file behind a storage URL (an SQLite database or a journal), or None (a server)."""
    if url.startswith("sqlite:///"):
        return Path(url.removeprefix("sqlite:///"))
    if url.startswith("journal:///"):
        return Path(url.removeprefix("journal://"))
    return None


def open_storage(url: str) -> Any:
    """The Optuna storage at `url`: an RDB URL (`sqlite:///<file>`, `postgresql://…`, `mysql://…`) or a
    journal file (`journal:///<file>`), created when missing. One sentence if it cannot be opened."""
    import optuna

    key = "hydra.sweeper.storage"
    scheme = url.partition(":")[0].split("+")[0]
    if scheme == "journal":
        path = storage_file(url)
        if path is None or path == Path("/"):
            raise AddresseeError(key, f"is {url!r}; a journal storage is journal:///<absolute path of its file>")
        _writable_folder(path, key)
        from optuna.storages.journal import JournalFileBackend

        return optuna.storages.JournalStorage(JournalFileBackend(str(path)))
    if scheme not in RDB_SCHEMES or "://" not in url:
        raise AddresseeError(
            key, f"is {url!r}, not a storage URL Optuna opens (sqlite:///<file>, postgresql://…, journal:///<file>)"
        )
    path = storage_file(url)
    if path is not None:
        _writable_folder(path, key)
    try:
        return optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": {"timeout": 60}} if path else None)
    except Exception as err:  # SQLAlchemy's errors: a missing driver, a refused connection, a corrupt file
        message = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise AddresseeError(key, f"{url!r} cannot be opened: {message[:300]}") from None


def _writable_folder(path: Path, where: str) -> None:
    if not path.is_absolute():
        raise AddresseeError(where, f"names {path}, a relative path; give the file's absolute path")
    if path.is_dir():
        raise AddresseeError(where, f"names {path}, a folder; give a file")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise AddresseeError(where, f"cannot make the folder {path.parent}: {err.strerror}") from None


def search_space(params: dict[str, str] | None, arguments: list[str]) -> tuple[dict[str, Any], list[str]]:
    """The distributions to sample (from `hydra.sweeper.params`, and from sweep overrides on the command
    line, which win), in the syntax of hydra-optuna-sweeper: `choice(a, b)` (categorical), `range(1, 9)`
    (integers, or floats with `step=`), `interval(1e-4, 1e-2)` (floats; ints when both ends are ints, e.g.
    `int(interval(1, 8))`), `tag(log, interval(…))` (log scale). Also: the command line's other overrides,
    passed to every trial unchanged."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser = OverridesParser.create()
    entries = {key: (f"hydra.sweeper.params.{key}", f"{key}={value}") for key, value in (params or {}).items()}
    fixed = []
    for text in arguments:
        override = parser.parse_override(text)  # Hydra parsed the command line already: this does not fail
        if override.is_sweep_override():
            entries[override.get_key_element()] = (f"the override {text}", text)
        else:
            fixed.append(text)
    space = {}
    for key, (where, text) in entries.items():
        try:
            override = parser.parse_override(text)
        except HydraException as err:
            raise AddresseeError(where, f"does not parse: {str(err).splitlines()[0]}") from None
        space[key] = distribution(override.value(), where)
    fixed = [text for text in fixed if parser.parse_override(text).get_key_element() not in space]
    return space, fixed


def distribution(value: Any, where: str) -> Any:
    """One search-space entry (a Hydra sweep, or a plain value: fixed) → its Optuna distribution."""
    from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, RangeSweep
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    log = "log" in getattr(value, "tags", set())
    if isinstance(value, ChoiceSweep):
        return CategoricalDistribution(cast(list, value.list))
    if isinstance(value, RangeSweep):
        start, stop, step = cast(tuple[Any, Any, Any], (value.start, value.stop, value.step))
        values = list(np.arange(start, stop, step))
        if not values:
            raise AddresseeError(where, f"is an empty range ({start} to {stop})")
        if all(isinstance(v, int) for v in (start, stop, step)):
            return IntDistribution(start, int(values[-1]), step=step)
        return FloatDistribution(float(start), float(values[-1]), step=float(step))
    if isinstance(value, IntervalSweep):
        low, high = cast(tuple[Any, Any], (value.start, value.end))
        if not low < high:
            raise AddresseeError(where, f"is an empty interval ({low} to {high})")
        if log and low <= 0:
            raise AddresseeError(where, f"is on a log scale but starts at {low}, not above 0")
        if isinstance(low, int) and isinstance(high, int):
            return IntDistribution(low, high, log=log)
        return FloatDistribution(float(low), float(high), log=log)
    if isinstance(value, (list, dict)) or hasattr(value, "tags"):
        raise AddresseeError(where, f"is {value!r}: a search space entry is choice, range, interval or a value")
    return CategoricalDistribution([value])  # a plain value: every trial gets it


def override_text(key: str, value: Any) -> str:
    """`key=value` as a Hydra override, a string quoted when it holds characters the grammar reserves."""
    if isinstance(value, str) and not value.replace("_", "").replace("-", "").replace(".", "").isalnum():
        return f"{key}='{value}'" if "'" not in value else f'{key}="{value}"'
    return f"{key}={value!r}" if isinstance(value, float) else f"{key}={value}"


def asking(url: str) -> AbstractContextManager[None]:
    """Ask for trials one process at a time when the storage is a local file (see the module's docstring)."""
    path = storage_file(url)
    return locked(path.with_name(path.name + ".lock") if path else None)


def owner() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def is_stale(trial: Any, now: float) -> bool:
    """A RUNNING trial whose process is gone: on this host and not alive, or unstamped for `STALE_S`."""
    host, _, pid = str(trial.user_attrs.get(OWNER_ATTR, ":")).partition(":")
    if host == socket.gethostname() and pid.isdigit() and int(pid) != os.getpid():
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            pass
    stamp = trial.user_attrs.get(HEARTBEAT_ATTR)
    started = trial.datetime_start.timestamp() if trial.datetime_start else now
    return now - float(stamp if stamp is not None else started) > STALE_S


def fail_stale(study: Any) -> list[int]:
    """Mark failed the RUNNING trials of sweep processes that are gone; their numbers."""
    from optuna.trial import TrialState

    now = time.time()
    stale = [t for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)) if is_stale(t, now)]
    for trial in stale:
        study._storage.set_trial_user_attr(trial._trial_id, "addressee.failure", "its sweep process ended")
        study.tell(trial.number, state=TrialState.FAIL, skip_if_finished=True)
    return [t.number for t in stale]


def counted(study: Any) -> int:
    """The trials that count towards `n_trials`: finished, pruned, or running in a live process."""
    from optuna.trial import TrialState

    states = (TrialState.COMPLETE, TrialState.PRUNED, TrialState.RUNNING, TrialState.WAITING)
    return len(study.get_trials(deepcopy=False, states=states))


class Heartbeat:
    """Stamps the given trials every `HEARTBEAT_S` from a thread, while a batch of them runs."""

    def __init__(self, study: Any, trial_ids: list[int]):
        self.storage, self.ids = study._storage, trial_ids
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._beat, daemon=True, name="optuna-heartbeat")

    def _beat(self) -> None:
        while not self.stop.wait(HEARTBEAT_S):
            for trial_id in self.ids:
                try:
                    self.storage.set_trial_user_attr(trial_id, HEARTBEAT_ATTR, time.time())
                except Exception:  # a trial told meanwhile, a storage that hiccups: the next beat tries again
                    pass

    def __enter__(self) -> Heartbeat:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join()


def ask(study: Any, space: dict[str, Any], reseed: Callable[[int], Any]) -> Any:
    """A new trial with the sampler seeded for its number, stamped with this process as its owner."""
    study.sampler = reseed(len(study.get_trials(deepcopy=False)))  # the trial's number, under `asking`
    trial = study.ask(space)
    study._storage.set_trial_user_attr(trial._trial_id, OWNER_ATTR, owner())
    study._storage.set_trial_user_attr(trial._trial_id, HEARTBEAT_ATTR, time.time())
    return trial


def outcome(value: Any) -> tuple[str, float | None]:
    """What a job returned → ("complete", value), ("pruned", None) or ("fail", None)."""
    import optuna

    if isinstance(value, optuna.TrialPruned):
        return "pruned", None
    if isinstance(value, BaseException) or value is None:
        return "fail", None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return "fail", None
    return ("complete", number) if math.isfinite(number) else ("fail", None)
