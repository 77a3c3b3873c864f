"""Addressee annotations → utterances (method §2–3.1), for the preprocessing of recorded corpora.

Readers: the Vernissage per-person XML (40 ms entries), and a plain CSV of utterances
(`speaker,start_ms,end_ms,addressee`). Each corpus's own addressee names are mapped to
ROBOT / LEFT / RIGHT / GROUP by a configurable table; silence is skipped, an unknown name is counted
as a dropped utterance, never silently lost.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from addressee import grid
from addressee.errors import AddresseeError
from addressee.grid import FRAME_MS
from addressee.labels import ADDRESSEES, REFERENCE_NAMES

ENTRY_MS = 40  # Vernissage annotation resolution
#: Corpus names → store names; extend with `preprocess.addressee_map`.
DEFAULT_MAPPING: dict[str, str] = {**REFERENCE_NAMES, **{name: name for name in ADDRESSEES}}
SILENCE = frozenset({"", "NOLABEL", "SILENCE", "NONE", "NAN"})


@dataclass(frozen=True)
class Utterance:
    """One utterance of one speaker; `end_ms` exclusive, `end_ms − start_ms` a multiple of 80 ms."""

    speaker: str
    start_ms: int
    end_ms: int
    addressee: str

    @property
    def n_frames(self) -> int:
        return grid.n_frames(self.start_ms, self.end_ms)

    def frame_times(self) -> np.ndarray:
        """The centre of each 80 ms window (as the reference samples its frames)."""
        return grid.sample_times(self.start_ms, self.n_frames)


def _keep_or_count(
    utterances: list[Utterance], drops: Counter, speaker: str, start: int, end: int, name: str, mapping: dict[str, str]
) -> None:
    """Silence is skipped; under 80 ms or an unknown name is a counted drop; else an utterance,
    its length rounded up to a multiple of 80 ms (method §3.1)."""
    if name.upper() in SILENCE:
        return
    if end - start < FRAME_MS:
        drops["too short"] += 1
    elif name not in mapping:
        drops["unknown label"] += 1
        drops[f"unknown label {name!r}"] += 1
    else:
        utterances.append(Utterance(speaker, start, grid.rounded_end(start, end), mapping[name]))


def utterances_from_entries(
    speaker: str, times_ms: np.ndarray, labels: list[str | None], mapping: dict[str, str] | None = None
) -> tuple[list[Utterance], Counter]:
    """method §3.1: maximal runs of consecutive 40 ms entries with one addressee (a gap over 40 ms or a
    change of addressee ends a run); runs under 80 ms are dropped; lengths are rounded up to a
    multiple of 80 ms. Returns the utterances and the counted drops (`too short`, `unknown label`)."""
    mapping = DEFAULT_MAPPING if mapping is None else mapping
    drops: Counter = Counter()
    utterances: list[Utterance] = []
    order = np.argsort(times_ms, kind="stable")
    times = np.asarray(times_ms, dtype=np.int64)[order]
    names = [("" if labels[i] is None else str(labels[i]).strip()) for i in order]
    start = 0
    for i in range(1, len(times) + 1):
        ends = i == len(times) or names[i] != names[start] or times[i] - times[i - 1] > ENTRY_MS
        if not ends:
            continue
        name, first, last = names[start], int(times[start]), int(times[i - 1])
        start = i
        _keep_or_count(utterances, drops, speaker, first, last + ENTRY_MS, name, mapping)
    return utterances, drops


def read_vernissage_xml(path: str | Path) -> tuple[np.ndarray, list[str | None]]:
    """`annotations_person{1,2}.xml`: entries with `<milliseconds>` and a child holding `<addressee>`."""
    path = Path(path)
    if not path.is_file():
        raise AddresseeError(path, "annotation file is missing")
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as err:
        raise AddresseeError(path, f"is not readable XML ({err})") from None
    times, labels = [], []
    for number, entry in enumerate(root, start=1):
        ms = entry.find("milliseconds")
        addressee = entry.find(".//addressee")
        if ms is None or ms.text is None:
            raise AddresseeError(path, f"entry {number} has no <milliseconds>")
        try:
            times.append(int(float(ms.text)))
        except ValueError:
            raise AddresseeError(path, f"entry {number} has a non-numeric <milliseconds> {ms.text!r}") from None
        labels.append(addressee.text if addressee is not None else None)
    return np.asarray(times, dtype=np.int64), labels


def read_utterance_csv(path: str | Path, mapping: dict[str, str] | None = None) -> tuple[list[Utterance], Counter]:
    """`speaker,start_ms,end_ms,addressee`, one utterance a row (times in the video's clock)."""
    path = Path(path)
    mapping = DEFAULT_MAPPING if mapping is None else mapping
    if not path.is_file():
        raise AddresseeError(path, "annotation file is missing")
    try:
        table = pd.read_csv(path, dtype={"speaker": str, "addressee": str}, keep_default_na=False)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        raise AddresseeError(path, f"is not a readable CSV file ({err})") from None
    missing = {"speaker", "start_ms", "end_ms", "addressee"} - set(table.columns)
    if missing:
        raise AddresseeError(path, f"missing column(s) {', '.join(sorted(missing))}")
    drops: Counter = Counter()
    utterances: list[Utterance] = []
    for row_number, row in enumerate(table.itertuples(index=False), start=2):
        try:
            start, end = int(row.start_ms), int(row.end_ms)
        except ValueError:
            raise AddresseeError(path, f"row {row_number}: start_ms/end_ms are not whole numbers") from None
        if end <= start:
            raise AddresseeError(path, f"row {row_number}: end_ms {end} is not after start_ms {start}")
        _keep_or_count(utterances, drops, row.speaker, start, end, row.addressee.strip(), mapping)
    check_overlaps(utterances, path)
    return utterances, drops


def read_elan(
    path: str | Path, tiers: dict[str, str], mapping: dict[str, str] | None = None
) -> tuple[list[Utterance], Counter]:
    """An ELAN `.eaf` file: one tier per speaker (`tiers`: speaker → tier name), each annotation an
    utterance whose value is its addressee."""
    from pympi.Elan import Eaf

    path = Path(path)
    mapping = DEFAULT_MAPPING if mapping is None else mapping
    if not path.is_file():
        raise AddresseeError(path, "ELAN file is missing")
    try:
        eaf = Eaf(str(path))
    except Exception as err:  # pympi raises bare exceptions for malformed files
        raise AddresseeError(path, f"is not a readable ELAN file ({type(err).__name__}: {err})") from None
    drops: Counter = Counter()
    utterances: list[Utterance] = []
    for speaker, tier in tiers.items():
        if tier not in eaf.tiers:
            raise AddresseeError(path, f"has no tier {tier!r} (for speaker {speaker!r}); tiers: {sorted(eaf.tiers)}")
        for start, end, value, *_ in eaf.get_annotation_data_for_tier(tier):
            _keep_or_count(utterances, drops, speaker, int(start), int(end), (value or "").strip(), mapping)
    check_overlaps(utterances, path)
    return utterances, drops


def check_overlaps(utterances: list[Utterance], where: str | Path) -> None:
    """One speaker cannot say two things at once: overlapping utterances are an annotation error."""
    by_speaker: dict[str, list[Utterance]] = {}
    for u in utterances:
        by_speaker.setdefault(u.speaker, []).append(u)
    for speaker, own in by_speaker.items():
        own.sort(key=lambda u: u.start_ms)
        for a, b in zip(own, own[1:], strict=False):
            if b.start_ms < a.end_ms:
                raise AddresseeError(
                    where,
                    f"utterances of speaker {speaker!r} overlap: {a.start_ms}–{a.end_ms} ms and "
                    f"{b.start_ms}–{b.end_ms} ms (after rounding up to 80 ms)",
                )
