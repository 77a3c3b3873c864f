"""What the speech tracker finds (docs/speakers.md): a stretch of speech and who said it, the decisions it
hands the estimator, and the columns of the utterance CSV they are written as."""

from __future__ import annotations

from dataclasses import dataclass

#: The CSV `python -m addressee.speakers` writes: what preprocessing and `estimate` read, plus how sure.
COLUMNS = (
    "speaker",
    "start_ms",
    "end_ms",
    "confidence",
    "source",
    "sound_speaker",
    "sound_confidence",
    "sight_speaker",
    "sight_confidence",
)


@dataclass
class FoundUtterance:
    """A stretch of speech and who said it. `speaker` None: nobody could be named (then it is not an
    utterance for the estimator). `known_ms`: the stream time at which the speaker was named."""

    start_ms: float
    end_ms: float | None = None
    speaker: str | None = None
    confidence: float = 0.0
    source: str = ""
    sound: tuple[str | None, float] = (None, 0.0)
    sight: tuple[str | None, float] = (None, 0.0)
    onset_known_ms: float = 0.0  # when voice activity confirmed it (a hand-over: when it was found)
    known_ms: float | None = None
    handed_over: bool = False  # it began where another person's turn ended, without a pause

    def row(self) -> dict[str, object]:
        return {
            "speaker": self.speaker or "",
            "start_ms": int(round(self.start_ms)),
            "end_ms": int(round(self.end_ms if self.end_ms is not None else self.start_ms)),
            "confidence": round(self.confidence, 4),
            "source": self.source,
            "sound_speaker": self.sound[0] or "",
            "sound_confidence": round(self.sound[1], 4),
            "sight_speaker": self.sight[0] or "",
            "sight_confidence": round(self.sight[1], 4),
        }


@dataclass(frozen=True)
class SpeechEvent:
    """`speaker` starts talking at `time_ms` (or, with speaker None, the talk ends there), decided at
    stream time `known_ms` (≥ time_ms: the decision's latency)."""

    speaker: str | None
    time_ms: float
    known_ms: float
    utterance: FoundUtterance
