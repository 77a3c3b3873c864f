"""Who speaks, from the cues' answers (docs/speakers.md): the sound's and the mouths' answers fused, and
the one person in view judged by their mouth. Each answer is (speaker or None, confidence in [0, 1])."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from addressee.perception.vision.frame import ALONE
from addressee.perception.vision.mouth_motion import MouthMotion

#: The confidence in the one person in view as the speaker when their mouth was not measured (no face
#: found, or no sight cue): nothing says otherwise, nothing confirms it.
ALONE_UNSEEN_CONFIDENCE = 0.5


def fuse(sound: tuple[str | None, float], sight: tuple[str | None, float]) -> tuple[str | None, float, str]:
    """The speaker from the two cues: the one that named someone, or both agreeing (confidence combined
    as independent), or the more confident when they disagree. Returns (speaker, confidence, source)."""
    (s_side, s_conf), (m_side, m_conf) = sound, sight
    if s_side is None and m_side is None:
        return None, 0.0, ""
    if m_side is None:
        return s_side, s_conf, "sound"
    if s_side is None:
        return m_side, m_conf, "sight"
    if s_side == m_side:
        return s_side, 1.0 - (1.0 - s_conf) * (1.0 - m_conf), "sound+sight"
    return (s_side, s_conf - m_conf, "sound") if s_conf >= m_conf else (m_side, m_conf - s_conf, "sight")


def lone_speaker(motion: MouthMotion | None, start_ms: float, end_ms: float) -> tuple[str | None, float]:
    """The one person in view as the speaker, and how sure: their mouth's speaking score over the stretch
    (`motion`'s side `ALONE`) against the threshold (capped at 1), `ALONE_UNSEEN_CONFIDENCE` when it was
    not measured. A mouth measured still (under `motion.still_threshold`, `mouth_motion.STILL_SCORE`) says
    that someone out of view speaks: nobody is named (the tracker waits a window before it believes that:
    `too_soon_to_call_still`)."""
    if motion is None:
        return ALONE, ALONE_UNSEEN_CONFIDENCE
    score, _ = motion.score(ALONE, start_ms, end_ms)
    if not np.isfinite(score):
        return ALONE, ALONE_UNSEEN_CONFIDENCE
    if score < motion.still_threshold:
        return None, 0.0
    return ALONE, min(1.0, float(score) / motion.threshold)


def too_soon_to_call_still(motion: MouthMotion | None, start_ms: float, end_ms: float) -> bool:
    """Whether the one person in view looks still (`lone_speaker` names nobody) on less than a window of
    watching: a few frames of a talker's mouth between two syllables look still too (on real talking
    heads, 4 frames of a speaker scored 0.005), so the decision waits for `motion.window_ms`."""
    return (
        motion is not None
        and end_ms - start_ms < motion.window_ms
        and lone_speaker(motion, start_ms, end_ms)[0] is None
    )


def alone_in_view(in_view: Iterable[tuple[float, int]], start_ms: float, end_ms: float) -> bool:
    """Whether exactly one person was in view in every frame (time ms, people in it) seen from `start_ms`
    to `end_ms`; with none seen there yet, in the last frame seen."""
    seen = list(in_view)
    counts = [n for t, n in seen if start_ms <= t <= end_ms] or [n for _, n in seen[-1:]]
    return bool(counts) and all(n == 1 for n in counts)
