"""The test-time metric keys of method §10 and the time buckets of §8, defined once: the evaluation logs
them, the run prints them, the report reads them back from MLflow. (The per-epoch keys — train/loss,
val/loss, val/acc — are the LightningModule's, in `addressee.models.module`.)"""

from __future__ import annotations

#: Test levels (method §8) and how tables name them.
LEVELS: dict[str, str] = {"sequence": "sequences", "utterance": "utterances", "first": "first seq."}
#: Incremental buckets (method §8): (name, sequences voted over — None for all, minimum sequences in the utterance).
BUCKETS: tuple[tuple[str, int | None, int], ...] = (
    ("0.8s", 1, 1),
    ("1.6s", 2, 2),
    ("2.4s", 3, 3),
    ("over2.4s", None, 3),
)
BUCKET_NAMES: tuple[str, ...] = tuple(name for name, _, _ in BUCKETS)
#: Per-class scores logged for the sequence level.
CLASS_METRICS: tuple[str, ...] = ("precision", "recall", "f1")
SPECIFICITY = "test/sequence/specificity"  # binary head only, ADDRESSED positive
#: How many sequences the fold tested: the weight of a fold in a protocol average over folds (method §14).
TEST_SEQUENCES = "test/sequences"


def level_key(level: str, metric: str = "f1_weighted") -> str:
    """`test/<level>/<metric>`, e.g. `test/utterance/f1_weighted`."""
    return f"test/{level}/{metric}"


def class_key(name: str, metric: str) -> str:
    """`test/sequence/<CLASS>/<metric>`, e.g. `test/sequence/ROBOT/recall`."""
    return f"test/sequence/{name}/{metric}"


def bucket_key(bucket: str, metric: str = "f1_weighted") -> str:
    """`test/incremental/<bucket>/<metric>`, e.g. `test/incremental/1.6s/f1_weighted`."""
    return f"test/incremental/{bucket}/{metric}"
