"""The synthetic corpus's slots rendered in worker processes, for `corpus.generate(jobs=N)`.

Each worker is a new interpreter (`python -m addressee.data.synthetic.parallel`) that imports only the
generator: not the caller's own `__main__` (`train.py`, with Lightning and MLflow), as a spawned
multiprocessing child would, and nothing of the caller's threads, as a forked one would. Worker w renders
slots w, w + N, w + 2N, … into the store being built and tells the parent, one line at a time on its
standard output, the frames it has rendered (for the progress bar) and each slot's report.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
from dataclasses import asdict
from pathlib import Path

from tqdm import tqdm

from addressee.data.synthetic.corpus import SlotReport, SyntheticConfig, write_slot
from addressee.errors import AddresseeError

_PACKAGE_ROOT = str(Path(__file__).resolve().parents[3])  # the folder that holds `addressee/`


def render_in_workers(config: SyntheticConfig, store: Path, jobs: int, bar: tqdm) -> list[SlotReport]:
    """Render every slot of `config` into `store` with `jobs` worker processes; their reports in slot
    order. A worker's bad-input error is raised here as it was raised there; any other failure as a
    RuntimeError with the end of the worker's error output. A worker that fails, or an interrupt, stops
    the others."""
    path = os.pathsep.join(p for p in (_PACKAGE_ROOT, os.environ.get("PYTHONPATH")) if p)
    env = {**os.environ, "PYTHONPATH": path}  # the workers run the caller's copy of the package
    settings = json.dumps(asdict(config))
    shares = [list(range(config.n_slots))[w::jobs] for w in range(jobs)]
    reports: dict[int, SlotReport] = {}
    errors: list[AddresseeError] = []
    lock = threading.Lock()

    def follow(worker: subprocess.Popen) -> None:
        assert worker.stdout is not None
        for line in worker.stdout:
            kind, _, rest = line.rstrip("\n").partition(" ")
            with lock:
                if kind == "frames":
                    bar.update(int(rest))
                elif kind == "slot":
                    index, fields = json.loads(rest)
                    reports[index] = SlotReport(**fields)
                elif kind == "error":
                    errors.append(AddresseeError(*json.loads(rest)))

    workers, logs, threads, stopped = [], [], [], set()
    try:
        for share in shares:
            log = tempfile.TemporaryFile()
            command = [sys.executable, "-m", __name__, str(store), settings, ",".join(map(str, share))]
            worker = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=log, env=env, text=True)
            workers.append(worker)
            logs.append(log)
            threads.append(threading.Thread(target=follow, args=(worker,), daemon=True))
            threads[-1].start()
        while any(thread.is_alive() for thread in threads):  # in short waits: a signal is raised here at once
            for thread in threads:
                thread.join(0.05)
            failed = [thread for worker, thread in zip(workers, threads, strict=True) if worker.poll()]
            if failed:  # its last lines read (it has exited); the others are stopped
                failed[0].join()
                break
        for i, (worker, thread) in enumerate(zip(workers, threads, strict=True)):
            if thread.is_alive():  # still rendering while another one failed
                worker.kill()
                stopped.add(i)
            worker.wait()  # (one whose output has ended is exiting, or has)
    finally:
        for worker in workers:  # an interrupt, or an error here: none is left running
            if worker.poll() is None:
                worker.kill()
                worker.wait()
    if errors:
        raise errors[0]
    for i, (worker, log, share) in enumerate(zip(workers, logs, shares, strict=True)):
        log.seek(0)
        tail = log.read().decode(errors="replace").strip()[-2000:]
        log.close()
        if worker.returncode != 0 and i not in stopped:
            code = worker.returncode
            raise RuntimeError(f"the synthetic-corpus worker for slots {share} exited with {code}:\n{tail}")
    missing = sorted(set(range(config.n_slots)) - set(reports))
    if missing:  # a worker that exited 0 has reported every slot it wrote
        raise RuntimeError(f"the synthetic-corpus workers reported no slot {missing}")
    return [reports[i] for i in range(config.n_slots)]


class _Lines:
    """`render_slot`'s progress bar in a worker: each update becomes a line to the parent."""

    def update(self, n: int) -> None:
        print("frames", n, flush=True)


def main(argv: list[str]) -> int:
    """A worker: `STORE CONFIG_JSON SLOTS` (slot indices separated by commas)."""
    store, settings, slots = argv
    try:
        config = SyntheticConfig(**json.loads(settings))
        for index in map(int, slots.split(",")):
            report = write_slot(config, index, Path(store), _Lines())
            print("slot", json.dumps([index, asdict(report)]), flush=True)
    except AddresseeError as err:
        print("error", json.dumps([err.where, err.problem]), flush=True)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
