"""`python -m addressee.data summary [Hydra overrides]`, `python -m addressee.data import-reference SRC DEST`
and `python -m addressee.data export-reference STORE DEST`."""

from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd

from addressee.config import compose
from addressee.errors import exit_on_error
from addressee.labels import ADDRESSEES
from addressee.schemas import check


def summary_table(store) -> pd.DataFrame:
    """Per-slot counts: sequences per addressee (after flipping), flipped copies, utterances, speakers,
    and the share of the speaker's keypoints that were not detected."""
    seq = store.sequences
    counts = pd.crosstab(seq["slot_name"], seq["addressee"]).reindex(columns=list(ADDRESSEES), fill_value=0)
    counts.insert(0, "sequences", counts.sum(axis=1))
    grouped = seq.groupby("slot_name")
    counts["flipped"] = grouped["flipped"].sum()
    counts["utterances"] = grouped.apply(
        lambda g: g[["utterance", "flipped"]].drop_duplicates().shape[0], include_groups=False
    )
    counts["speakers"] = grouped["speaker"].nunique()
    counts["missing_keypoints"] = [float((slot.poses[..., 2] == 0).mean()) for slot in store.slots]
    return counts.reindex(store.slot_names)


@exit_on_error
def summary(overrides: list[str]) -> None:
    from addressee.data.datamodule import resolve_store
    from addressee.data.store import SequenceStore

    cfg = compose(overrides)
    check("train", cfg)  # the data group's keys, as a run checks them
    data = cfg.data
    start = time.perf_counter()
    root = resolve_store(data.source, data.path, data.synthetic, data.flip)
    store = SequenceStore(root)
    opened = time.perf_counter() - start
    table = summary_table(store)
    frames = sum(len(s.frames) for s in store.slots)
    missing = float(np.mean(np.concatenate([(s.poses[..., 2] == 0).ravel() for s in store.slots])))
    with pd.option_context("display.width", 160, "display.max_columns", 20, "display.float_format", "{:.3f}".format):
        kind = store.meta.get("kind", "?")
        print(f"store {root}  ({kind}, {len(store.slot_names)} slots, {frames} frames, ready in {opened:.1f} s)")
        print(table.to_string())
    print(f"missing keypoints (speaker pose, confidence 0): {missing:.1%}")
    totals = table[list(ADDRESSEES)].sum()
    print(f"sequences {int(totals.sum())} " + " ".join(f"{name} {int(totals[name])}" for name in ADDRESSEES))


@exit_on_error
def import_reference_command(args: argparse.Namespace) -> None:
    from addressee.data.reference import import_reference

    reports = import_reference(args.source, args.dest, args.labels, swap_keypoints=not args.no_swap)
    for slot, report in reports.items():
        print(
            f"{slot}: {report['sequences_in_file']} sequences in the label file "
            f"({report['flipped_in_file']} already flipped) -> {report['sequences']} in the store"
        )
    print(f"wrote {args.dest}")


@exit_on_error
def export_reference_command(args: argparse.Namespace) -> None:
    from addressee.data.reference import export_reference

    addressees = ("ROBOT", "LEFT", "RIGHT") if args.three_class else None
    written = export_reference(args.store, args.dest, args.labels, addressees)
    print(f"wrote {args.dest}: {sum(written.values())} sequences in {len(written)} slots ({args.labels})")


@exit_on_error
def raw_synthetic_command(args: argparse.Namespace) -> None:
    from addressee.data.synthetic import SyntheticConfig
    from addressee.data.synthetic.raw import write_raw_corpus

    config = SyntheticConfig(seed=args.seed, scale=args.scale, n_slots=args.n_slots, abutting=args.abutting)
    print(f"wrote {write_raw_corpus(config, args.dest, codec=args.codec, sound=not args.no_sound)}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m addressee.data", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("summary", help="per-slot and per-class sequence counts of the configured corpus")
    p.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. data=synthetic data.synthetic.scale=0.1")
    p = sub.add_parser("import-reference", help="convert the reference implementation's dataset_slots/ into a store")
    p.add_argument("source", help="the dataset_slots/ folder")
    p.add_argument("dest", help="the store directory to write")
    p.add_argument("--labels", default="lstm_label_no_doubles.csv", help="label file name in each slot folder")
    p.add_argument(
        "--no-swap", action="store_true", help="flip without swapping left/right keypoints (the reference's flip)"
    )
    p = sub.add_parser("export-reference", help="write a store as the reference implementation's dataset_slots/")
    p.add_argument("store", help="the store directory to read")
    p.add_argument("dest", help="the dataset_slots/ folder to write")
    p.add_argument(
        "--labels", default="lstm_label_augmented_no_doubles.csv", help="label file name in each slot folder"
    )
    p.add_argument("--three-class", action="store_true", help="leave out GROUP sequences (the reference's 3 classes)")
    p = sub.add_parser("raw-synthetic", help="write the synthetic corpus as videos + OpenPose JSON + annotations")
    p.add_argument("dest", help="the corpus folder to write (one folder per slot)")
    p.add_argument("--scale", type=float, default=1.0)
    p.add_argument("--n-slots", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--codec", choices=["ffv1", "mp4v"], default="ffv1", help="ffv1: lossless (default); mp4v: lossy MPEG-4"
    )
    p.add_argument(
        "--no-sound", action="store_true", help="no sound track (naovideo.wav, the video's audio, recording.json)"
    )
    p.add_argument(
        "--abutting", type=float, default=0.0, help="share of speaker changes without a pause (turns that abut)"
    )
    args = parser.parse_args(argv)
    commands = {
        "summary": lambda: summary(args.overrides),
        "import-reference": lambda: import_reference_command(args),
        "export-reference": lambda: export_reference_command(args),
        "raw-synthetic": lambda: raw_synthetic_command(args),
    }
    commands[args.command]()


if __name__ == "__main__":
    main()
