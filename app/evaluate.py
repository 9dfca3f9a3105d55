"""The paper's tables on a dataset: ML ranking and every feature set x scenario x mode."""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from app.batch import Row, ml_scores, run_config, score_outcomes
from perception.size import SizeEstimate
from reasoner.dataset import Detection
from reasoner.kb import KnowledgeBase
from reasoner.pipeline import Mode, Outcome, ReasonerConfig
from reasoner.qualities import FeatureSet
from reasoner.quantise import area_bin, thickness_bin
from reasoner.selection import Scenario


@dataclass(frozen=True)
class SizeAccuracy:
    """How well the estimates match the true sizes (where the dataset has them)."""

    n: int
    area_bin_acc: float
    thickness_bin_acc: float
    median_rel_area_error: float

    def as_dict(self) -> dict[str, float | int]:
        return dataclasses.asdict(self)


def size_accuracy(
    kb: KnowledgeBase, dets: Sequence[Detection], estimates: Sequence[SizeEstimate | str]
) -> SizeAccuracy | None:
    pairs: list[tuple[float, float | None, SizeEstimate]] = [
        (d.true_front_area_m2, d.true_depth_m, e)
        for d, e in zip(dets, estimates, strict=True)
        if not isinstance(e, str) and d.true_front_area_m2 is not None
    ]
    if not pairs:
        return None
    th = kb.thresholds
    area_ok = [area_bin(e.front_area_m2, th) == area_bin(a, th) for a, _, e in pairs]
    thick = [
        thickness_bin(e.depth_m, th) == thickness_bin(d, th) for _, d, e in pairs if d is not None
    ]
    rel = sorted(abs(e.front_area_m2 / a - 1) for a, _, e in pairs)
    mid = len(rel) // 2
    median = rel[mid] if len(rel) % 2 else (rel[mid - 1] + rel[mid]) / 2
    return SizeAccuracy(
        n=len(pairs),
        area_bin_acc=sum(area_ok) / len(area_ok),
        thickness_bin_acc=sum(thick) / len(thick) if thick else math.nan,
        median_rel_area_error=median,
    )


def table(
    kb: KnowledgeBase,
    dets: Sequence[Detection],
    estimates: Sequence[SizeEstimate | str],
    base: ReasonerConfig,
    features: Sequence[FeatureSet] = tuple(FeatureSet),
    scenarios: Sequence[Scenario] = tuple(Scenario),
    modes: Sequence[Mode] = tuple(Mode),
) -> list[Row]:
    """The ML row, then one row per feature set x scenario x mode."""
    rows = [Row("ML ranking", None, None, None, ml_scores(dets))]
    for f in features:
        for s in scenarios:
            for m in modes:
                config = dataclasses.replace(base, features=f, mode=m)
                outcomes = run_config(kb, dets, estimates, config, s)
                rows.append(
                    Row(
                        f"Hybrid ({f.value})",
                        f.value,
                        s.value,
                        m.value,
                        score_outcomes(dets, outcomes),
                    )
                )
    return rows


_COLUMNS = [
    ("top1_acc", "Acc"),
    ("precision", "P"),
    ("recall", "R"),
    ("f1", "F1"),
    ("precision_weighted", "wP"),
    ("recall_weighted", "wR"),
    ("f1_weighted", "wF1"),
    ("p@5", "P@5"),
    ("ndcg@5", "nDCG@5"),
    ("hit@5", "Hit@5"),
]


def render(rows: Sequence[Row], default: tuple[str, str, str] | None, out: TextIO) -> None:
    """Markdown tables, one per scenario, as in the paper (Tables 1-4)."""
    head = "| method | mode | " + " | ".join(c for _, c in _COLUMNS) + " |"
    sep = "|" + "---|" * (len(_COLUMNS) + 2)

    def line(r: Row) -> str:
        d = r.scores.as_dict()
        mark = " *" if default and (r.features, r.scenario, r.mode) == default else ""
        return (
            f"| {r.name}{mark} | {r.mode or '-'} | "
            + " | ".join(f"{d[k]:.3f}" for k, _ in _COLUMNS)
            + " |"
        )

    ml = [r for r in rows if r.scenario is None]
    out.write(f"ML ranking (n={ml[0].scores.n})\n\n{head}\n{sep}\n")
    for r in ml:
        out.write(line(r) + "\n")
    for scenario, title in (
        (Scenario.BEST, "correcting only the wrong predictions (best case)"),
        (Scenario.WORST, "correcting all predictions (worst case)"),
        (Scenario.SELECTED, "correcting an automatically selected subset"),
    ):
        chosen = [r for r in rows if r.scenario == scenario.value]
        if not chosen:
            continue
        out.write(f"\nScenario '{scenario.value}': {title}\n\n{head}\n{sep}\n")
        for r in chosen:
            out.write(line(r) + "\n")
    if default:
        out.write("\n* the default configuration\n")


def write_predictions(
    path: Path,
    dets: Sequence[Detection],
    estimates: Sequence[SizeEstimate | str],
    outcomes: Sequence[Outcome | None],
) -> None:
    """One JSON line per detection: id, validated ranking, corrected, estimate, qualities."""
    with path.open("w") as fh:
        for d, e, o in zip(dets, estimates, outcomes, strict=True):
            row: dict[str, Any] = {"id": d.id}
            if o is None:
                row.update(ranking=d.ranking.as_dicts(), corrected=False, error=str(e))
                row.update(estimate=None, qualities=None)
            else:
                row.update(
                    ranking=o.ranking.as_dicts(),
                    corrected=o.corrected,
                    estimate=e.as_dict() if not isinstance(e, str) else None,
                    qualities=o.qualities.as_dict(),
                )
            fh.write(json.dumps(row) + "\n")
