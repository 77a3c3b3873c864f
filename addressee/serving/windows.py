"""An utterance's grid samples cut into windows as the offline sequences are (method §3.7), and each window
scored as it completes: the temporal part's probabilities, or the reason there are none, and the §8 vote
over the utterance's windows so far. `StreamingEstimator` takes the samples; this says which make a window."""

from __future__ import annotations

from addressee.data.sequences import MIN_FRAMES, sequence_frames
from addressee.data.store import FRAMES_PER_SEQUENCE
from addressee.serving.stages import Stages
from addressee.serving.utterance import Estimate, OpenUtterance


class Windows:
    """`regular(utterance, now)` after each grid sample taken, `final(utterance, now)` once the utterance
    has all its samples: the estimates they complete. `hop`: samples between regular windows. `stats`
    (the estimator's counters) gets `windows`, `estimates` and `too_short`; `missing` counts the windows
    without an estimate by reason."""

    def __init__(self, stages: Stages, classes: tuple[str, ...], hop: int, stats: dict[str, int]):
        self.stages, self.classes, self.hop, self.stats = stages, classes, hop, stats
        self.missing: dict[str, int] = {}

    def regular(self, utterance: OpenUtterance, now: float | None) -> list[Estimate]:
        """The last 10 samples, once there are 10 and every `hop` samples after."""
        n = utterance.taken
        if n < FRAMES_PER_SEQUENCE or (n - FRAMES_PER_SEQUENCE) % self.hop:
            return []
        utterance.last_end = n
        return [self._score(utterance, list(utterance.samples), now)]

    def final(self, utterance: OpenUtterance, now: float | None) -> list[Estimate]:
        """method §3.7's last sequence: the final 10 frames when ≥ 5 are new, or a short utterance padded."""
        n = utterance.taken
        if n < MIN_FRAMES:
            self.stats["too_short"] += 1
            return []
        if n < FRAMES_PER_SEQUENCE:
            samples = list(utterance.samples)
            return [self._score(utterance, [samples[i] for i in sequence_frames(n)[0]], now)]
        if n - utterance.last_end >= MIN_FRAMES:
            return [self._score(utterance, list(utterance.samples), now)]
        return []

    def _score(self, utterance: OpenUtterance, samples: list[tuple], now: float | None) -> Estimate:
        assert now is not None  # None only before any frame, when close() leaves no utterance a grid sample
        lost = [reason for _, embedding, reason in samples if embedding is None]
        probs = dict.fromkeys(self.classes, float("nan"))
        prediction = reason = ""
        if lost:
            reason = lost[0]
            self.missing[reason] = self.missing.get(reason, 0) + 1
        else:
            p = self.stages.decide([e for _, e, _ in samples])
            probs = {c: float(v) for c, v in zip(self.classes, p, strict=True)}
            prediction = self.classes[int(p.argmax())]
            assert utterance.vote is not None  # speech() gives every utterance its vote
            utterance.vote.add(p)
            self.stats["estimates"] += 1
        self.stats["windows"] += 1
        return utterance.estimate([t for t, _, _ in samples], now, prediction, probs, self.classes, reason)
