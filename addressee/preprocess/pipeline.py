"""method §3 end to end over a corpus folder, one slot at a time (`slot.process_slot`), into a
`StoreWriter`: resumable (finished slots are skipped, an interrupted slot is redone — it only ever
exists under a temporary name until complete), in parallel processes with `jobs` > 1, and summarised
with every drop counted by reason.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections import Counter
from pathlib import Path
from typing import Any, cast

from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from addressee.data.store import StoreWriter, check_store_output
from addressee.errors import AddresseeError, writing
from addressee.files import atomic_write_bytes
from addressee.labels import ADDRESSEES
from addressee.preprocess.slot import DROP_REASONS, process_slot
from addressee.schemas import check


def _process_and_write(slot_folder: str, cfg_container: dict, quiet: bool, position: int) -> tuple[str, dict]:
    """One slot, processed and written atomically (in a worker process when `jobs` > 1)."""
    cfg = OmegaConf.create(cfg_container)
    slot_dir = Path(slot_folder)
    with tqdm(desc=slot_dir.name, unit="frame", disable=quiet, position=position, leave=True) as bar:
        slot, report = process_slot(slot_dir, cfg, bar)
    report["fingerprint"] = slot_fingerprint(slot_dir, cfg_container)
    StoreWriter(cfg.output).write_slot(slot, report)
    return slot_dir.name, report


#: Keys that say where a store goes or how fast it is made, not what goes into it.
NOT_FINGERPRINTED = ("output", "jobs", "corpus")
#: Files up to this size are fingerprinted by content (annotations, pose JSON); larger ones (the video)
#: by size and modification time.
CONTENT_HASHED_BYTES = 1 << 20


def slot_fingerprint(slot_dir: Path, container: dict) -> str:
    """A hash of everything a slot's sequences come from: every file of its folder and the settings."""
    digest = hashlib.sha256()
    settings = {k: v for k, v in container.items() if k not in NOT_FINGERPRINTED}
    settings["video"] = container["corpus"]["video"]
    digest.update(json.dumps(settings, sort_keys=True, default=str).encode())
    for path in sorted(p for p in slot_dir.rglob("*") if p.is_file()):
        stat = path.stat()
        digest.update(str(path.relative_to(slot_dir)).encode())
        if stat.st_size <= CONTENT_HASHED_BYTES:
            digest.update(hashlib.sha256(path.read_bytes()).digest())
        else:
            digest.update(f"{stat.st_size}:{stat.st_mtime_ns}".encode())
    return digest.hexdigest()[:16]


def preprocess(cfg: DictConfig, quiet: bool = False) -> dict:
    """All slots of `cfg.corpus.root` into the store at `cfg.output`; returns (and saves) the summary.

    A slot already in the store is kept when it was made from the same files and settings (its
    fingerprint, in its report.json) and redone otherwise: a rerun resumes, and never keeps a slot made
    from other inputs. `jobs` > 1 processes slots in parallel processes — video decoding is the
    bottleneck, and slots are independent. The output must be empty or a store."""
    check("preprocess", cfg)  # every key's type and range (addressee/schemas/preprocess.py)
    root = Path(cfg.corpus.root)
    if not root.is_dir():
        raise AddresseeError(root, "corpus folder is missing")
    names = list(cfg.corpus.slots) if cfg.corpus.slots else sorted(d.name for d in root.iterdir() if d.is_dir())
    if not names:
        raise AddresseeError(root, "holds no slot folders")
    jobs = cfg.jobs
    check_store_output(cfg.output)
    with writing(cfg.output):
        writer = StoreWriter(cfg.output)
    container = cast(dict[str, Any], OmegaConf.to_container(cfg, resolve=True))
    reports: dict[str, dict] = {}
    start = time.perf_counter()
    todo = []
    for name in names:
        report = writer.slot_report(name) if writer.has_slot(name) else None
        fingerprint = slot_fingerprint(root / name, container) if (root / name).is_dir() else None
        if report is not None and report.get("fingerprint") == fingerprint:
            reports[name] = report
            if not quiet:
                print(f"{name}: already in the store (same files and settings), kept")
            continue
        if report is not None and not quiet:
            print(f"{name}: in the store, but made from other files or settings: redone")
        todo.append(name)
    if jobs == 1 or len(todo) <= 1:
        for name in todo:
            reports[name] = _process_and_write(str(root / name), container, quiet, 0)[1]
    else:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [
                pool.submit(_process_and_write, str(root / n), container, quiet, i % jobs) for i, n in enumerate(todo)
            ]
            for future in futures:
                name, report = future.result()  # re-raises a worker's AddresseeError here
                reports[name] = report
    meta = {"kind": "preprocessed", "source": str(root.resolve()), "config": container}
    writer.finish(names, meta)
    summary = {
        "slots": {name: reports[name] for name in names},
        "total": _totals(reports),
        "seconds": round(time.perf_counter() - start, 2),
        "processed": todo,  # the slots made by this run; the others were kept from an earlier one
    }
    atomic_write_bytes(Path(cfg.output) / "preprocess_summary.json", json.dumps(summary, indent=2).encode())
    return summary


def _totals(reports: dict[str, dict]) -> dict:
    """The slots' counts summed: utterances, frames, pose work, sequences per addressee, drops per reason."""
    return {
        "utterances": sum(r["utterances"] for r in reports.values()),
        "frames_read": sum(r["frames_read"] for r in reports.values()),
        "frames_decoded": sum(r.get("frames_decoded", 0) for r in reports.values()),
        "pose_frames": sum(r.get("pose_frames", 0) for r in reports.values()),
        "pose_passes": sum(r.get("pose_passes", 0) for r in reports.values()),
        "pose_seconds": round(sum(r.get("pose_seconds", 0.0) for r in reports.values()), 3),
        "seeks": sum(r.get("seeks", 0) for r in reports.values()),
        "sequences": {a: sum(r["sequences"][a] for r in reports.values()) for a in ADDRESSEES},
        "dropped": {d: sum(r["dropped"][d] for r in reports.values()) for d in DROP_REASONS},
    }


def print_summary(summary: dict, output: str) -> None:
    total = summary["total"]
    processed = summary.get("processed", list(summary["slots"]))
    print(
        f"\nstore {output}: {len(summary['slots'])} slots, {total['utterances']} utterances, "
        f"{total['frames_read']} frames sampled ({total['frames_decoded']} decoded)"
    )
    if processed:  # the rate of this run's work only: kept slots cost nothing
        read = sum(summary["slots"][name]["frames_read"] for name in processed)
        print(f"  this run: {len(processed)} slots, {read} frames in {summary['seconds']} s "
              f"= {read / max(summary['seconds'], 1e-9):.0f} sampled frames/s")  # fmt: skip
    kept = len(summary["slots"]) - len(processed)
    if kept:
        print(f"  {kept} slots kept from an earlier run (same files and settings)")
    if total.get("pose_frames"):  # MediaPipe's own rate: the estimator, not the video or the crops
        seconds = max(total["pose_seconds"], 1e-9)
        print(
            f"  MediaPipe poses: {total['pose_frames']} frames, {total['pose_passes']} passes in {seconds:.1f} s "
            f"= {total['pose_frames'] / seconds:.1f} frames/s, {1000 * seconds / total['pose_passes']:.0f} ms a pass"
        )
    print("  sequences (after flipping): " + ", ".join(f"{a} {n}" for a, n in total["sequences"].items()))
    print("  dropped utterances: " + ", ".join(f"{r} {n}" for r, n in total["dropped"].items()))
    unknown: Counter[str] = Counter()
    for report in summary["slots"].values():
        unknown.update(report.get("unknown_labels", {}))
    if unknown:
        print("  unknown labels: " + ", ".join(f"{k} ×{v}" for k, v in unknown.most_common()))
    print(f"  summary saved as {Path(output) / 'preprocess_summary.json'}")
