"""How well speech was found, against an annotation (docs/speakers.md): detection error, onset and
offset error, and who-speaks accuracy per cue.

Definitions (times in ms; a segment is `(start_ms, end_ms)`):
- **Detection error rate** = (false alarm + missed detection) / total annotated speech, as
  pyannote.metrics' `DetectionErrorRate` with no collar: false alarm is found speech where the annotation
  has none, missed detection annotated speech where none was found, each the length of the union.
- **Onset / offset error**: each annotated utterance is matched to the found stretch that overlaps it
  most; the error is found − annotated (negative: early). Reported as the median absolute error and the
  mean signed one, over the matched utterances; `matched` is their share.
- **Attribution accuracy** per cue: over the matched utterances for which the cue named someone, the share
  where it named the annotated speaker; `coverage` is the share of matched utterances it named anyone for.
- **Speaker time**: over the annotated speech time (1 ms grid), the share credited to the right person
  (a found stretch covering that millisecond names the annotated speaker), to the wrong one, and to
  nobody (no stretch, or one named for nobody). Unlike the accuracy above, a stretch that holds two
  turns is credited in part: this is what splitting turns that abut improves.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

Segment = tuple[float, float]


def _mask(segments: Iterable[Segment], length: int) -> np.ndarray:
    """The union of segments on a 1 ms grid."""
    mask = np.zeros(length, bool)
    for start, end in segments:
        a, b = max(0, int(round(start))), min(length, int(round(end)))
        if b > a:
            mask[a:b] = True
    return mask


def detection_error(reference: Sequence[Segment], found: Sequence[Segment]) -> dict[str, float]:
    """Detection error rate and its parts (ms and rate) of `found` speech against `reference` speech."""
    length = int(np.ceil(max([e for _, e in [*reference, *found]], default=0.0))) + 1
    ref, hyp = _mask(reference, length), _mask(found, length)
    total = float(ref.sum())
    false_alarm, missed = float((hyp & ~ref).sum()), float((ref & ~hyp).sum())
    rate = (false_alarm + missed) / total if total else float("nan")
    return {
        "detection_error_rate": rate,
        "false_alarm_ms": false_alarm,
        "missed_ms": missed,
        "speech_ms": total,
        "false_alarm_rate": false_alarm / total if total else float("nan"),
        "miss_rate": missed / total if total else float("nan"),
    }


def match(reference: Sequence[Segment], found: Sequence[Segment]) -> list[int | None]:
    """For each annotated segment, the index of the found one that overlaps it most (None: none does)."""
    out: list[int | None] = []
    for start, end in reference:
        overlaps = [min(end, e) - max(start, s) for s, e in found]
        best = int(np.argmax(overlaps)) if overlaps else -1
        out.append(best if best >= 0 and overlaps[best] > 0 else None)
    return out


def boundary_errors(reference: Sequence[Segment], found: Sequence[Segment]) -> dict[str, float]:
    """Onset and offset errors of the matched annotated utterances (see the module's definitions)."""
    pairs = [(r, found[i]) for r, i in zip(reference, match(reference, found), strict=True) if i is not None]
    onset = np.array([f[0] - r[0] for r, f in pairs])
    offset = np.array([f[1] - r[1] for r, f in pairs])
    nan = float("nan")
    return {
        "utterances": len(reference),
        "matched": len(pairs) / len(reference) if len(reference) else nan,
        "onset_median_abs_ms": float(np.median(np.abs(onset))) if len(pairs) else nan,
        "onset_mean_ms": float(onset.mean()) if len(pairs) else nan,
        "offset_median_abs_ms": float(np.median(np.abs(offset))) if len(pairs) else nan,
        "offset_mean_ms": float(offset.mean()) if len(pairs) else nan,
    }


@dataclass(frozen=True)
class Attribution:
    accuracy: float  # of the matched utterances the cue named someone for
    coverage: float  # share of the matched utterances it named someone for
    named: int
    correct: int


def attribution(
    reference: Sequence[tuple[str, float, float]], found: Sequence[Segment], named: Sequence[str | None]
) -> Attribution:
    """Who-speaks accuracy of one cue: `reference` rows (speaker side, start, end), `found` stretches and
    the side the cue named for each (None: it named nobody)."""
    indices = match([(s, e) for _, s, e in reference], found)
    matched = [(row[0], named[i]) for row, i in zip(reference, indices, strict=True) if i is not None]
    decided = [(truth, side) for truth, side in matched if side is not None]
    correct = sum(truth == side for truth, side in decided)
    nan = float("nan")
    return Attribution(
        accuracy=correct / len(decided) if decided else nan,
        coverage=len(decided) / len(matched) if matched else nan,
        named=len(decided),
        correct=correct,
    )


def speaker_time(
    reference: Sequence[tuple[str, float, float]], found: Sequence[tuple[str | None, float, float]]
) -> dict[str, float]:
    """Speaker time (see the module's definitions): `reference` rows (speaker, start, end) and `found`
    ones (the speaker named, None for nobody; start; end). Returns the shares `credited`, `misattributed`
    and `unnamed` of the annotated speech (they sum to 1) and its length `speech_ms`."""
    length = int(np.ceil(max([e for _, _, e in [*reference, *found]], default=0.0))) + 1
    speakers = sorted({str(s) for s, _, _ in reference} | {str(s) for s, _, _ in found if s is not None})
    truth = {name: _mask([(a, b) for s, a, b in reference if s == name], length) for name in speakers}
    said = {name: _mask([(a, b) for s, a, b in found if s == name], length) for name in speakers}
    speech = _mask([(a, b) for _, a, b in reference], length)
    total = float(speech.sum())
    right, anyone = np.zeros(length, bool), np.zeros(length, bool)
    for n in speakers:  # overlapping annotated speakers: naming either one credits the millisecond
        right |= truth[n] & said[n]
        anyone |= said[n]
    credited, unnamed = float(right.sum()), float((speech & ~anyone).sum())
    nan = float("nan")
    return {
        "credited": credited / total if total else nan,
        "misattributed": (total - credited - unnamed) / total if total else nan,
        "unnamed": unnamed / total if total else nan,
        "speech_ms": total,
    }
