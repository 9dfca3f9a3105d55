"""ML rankings: entries best first, scored as distances or similarities."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from enum import StrEnum

from reasoner.errors import InvalidInput, UnknownLabels


class ScoreKind(StrEnum):
    """How to read a score: ``distance`` (lower is better) or ``similarity`` (higher)."""

    DISTANCE = "distance"
    SIMILARITY = "similarity"


@dataclass(frozen=True, slots=True)
class Entry:
    """One ranked candidate; a label repeats once per support image of its class."""

    label: str
    score: float


@dataclass(frozen=True)
class Ranking:
    """A ranking, best first. Construction checks scores; :meth:`check_labels` the labels."""

    entries: tuple[Entry, ...]
    score_kind: ScoreKind = ScoreKind.DISTANCE

    def __post_init__(self) -> None:
        if not self.entries:
            raise InvalidInput("the ranking is empty")
        bad = [i for i, e in enumerate(self.entries) if not math.isfinite(e.score)]
        if bad:
            raise InvalidInput(f"ranking scores must be finite numbers (entries {bad[:10]})")

    @classmethod
    def of(
        cls, pairs: Iterable[tuple[str, float]], score_kind: ScoreKind | str = ScoreKind.DISTANCE
    ) -> Ranking:
        return cls(tuple(Entry(str(lb), float(s)) for lb, s in pairs), ScoreKind(score_kind))

    def check_labels(self, known: Iterable[str]) -> None:
        """Raise :class:`UnknownLabels` listing every label outside ``known``."""
        known_set = set(known)
        unknown = [e.label for e in self.entries if e.label not in known_set]
        if unknown:
            raise UnknownLabels(unknown)

    def is_better(self, a: float, b: float) -> bool:
        """Whether score ``a`` is strictly better than ``b``."""
        return a < b if self.score_kind is ScoreKind.DISTANCE else a > b

    @property
    def top1(self) -> Entry:
        return self.entries[0]

    def labels(self) -> list[str]:
        return [e.label for e in self.entries]

    def classes(self) -> list[str]:
        """Distinct labels in rank order (the image-level class ranking)."""
        return list(dict.fromkeys(e.label for e in self.entries))

    def keep(self, allowed: Sequence[str] | set[str] | frozenset[str]) -> Ranking:
        """The entries whose label is in ``allowed``, order kept (may raise if none)."""
        return Ranking(tuple(e for e in self.entries if e.label in allowed), self.score_kind)

    def as_dicts(self) -> list[dict[str, object]]:
        return [{"label": e.label, "score": e.score} for e in self.entries]
