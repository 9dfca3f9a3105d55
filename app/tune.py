"""Cross-validated search of the selection rule (ε, i) and, if asked, an area-threshold scale.

Validation results do not depend on ε and i, only on whether a ranking is corrected, so each
detection's validated ranking is computed once (per threshold scale) and every (ε, i) pair
is scored by choosing, per detection, the validated or the ML ranking.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from app.detect import measurement_of
from perception.size import SizeEstimate
from reasoner.dataset import Detection
from reasoner.kb import KnowledgeBase
from reasoner.metrics import score
from reasoner.pipeline import ReasonerConfig, validate_ranking
from reasoner.selection import SelectionRule, decide


@dataclass(frozen=True)
class TuneResult:
    epsilon: float
    min_count: int
    k: int
    area_scale: float
    train_f1_weighted: float
    heldout_f1_weighted: float
    folds: int
    ml_f1_weighted: float


def _fold_of(det_id: str, folds: int) -> int:
    return int(hashlib.sha256(det_id.encode()).hexdigest(), 16) % folds


def tune(
    kb: KnowledgeBase,
    dets: Sequence[Detection],
    estimates: Sequence[SizeEstimate | str],
    base: ReasonerConfig,
    folds: int = 5,
    area_scales: Sequence[float] = (1.0,),
    progress: Callable[[int], None] | None = None,
) -> TuneResult:
    """Maximise the weighted F1 of the top-1 over ε, i (K fixed) and the area scale."""
    usable = [(d, e) for d, e in zip(dets, estimates, strict=True) if not isinstance(e, str)]
    k = base.rule.k
    tops = sorted(d.ranking.top1.score for d, _ in usable)
    eps_grid = sorted({tops[int(q * (len(tops) - 1))] for q in [i / 20 for i in range(21)]})
    eps_grid = [eps_grid[0] - 1.0, *eps_grid, eps_grid[-1] + 1.0]
    truths = [d.label or "" for d, _ in usable]
    ml_top = [d.ranking.labels() for d, _ in usable]
    always = dataclasses.replace(base, rule=SelectionRule(policy="always"))
    fold = [_fold_of(d.id, folds) for d, _ in usable]
    candidates = []  # (scale, eps, i, chosen rankings)
    for scale in area_scales:
        fixed = [
            validate_ranking(
                kb,
                d.ranking,
                dataclasses.replace(measurement_of(e), front_area_m2=e.front_area_m2 / scale),
                always,
            ).ranking.labels()
            for d, e in usable
        ]
        for eps in eps_grid:
            for i in range(1, k + 1):
                rule = SelectionRule(eps, i, k)
                chosen = [
                    fx if decide(d.ranking, rule).correct else ml
                    for (d, _), fx, ml in zip(usable, fixed, ml_top, strict=True)
                ]
                candidates.append((scale, eps, i, chosen))
        if progress:
            progress(1)

    def f1w(rankings: list[list[str]], members: list[int]) -> float:
        return score([truths[j] for j in members], [rankings[j] for j in members]).f1_weighted

    heldout = []
    for f in range(folds):
        train = [j for j in range(len(usable)) if fold[j] != f]
        test = [j for j in range(len(usable)) if fold[j] == f]
        if not test or not train:
            continue
        best = max(candidates, key=lambda c: f1w(c[3], train))
        heldout.append((f1w(best[3], test), len(test)))
    everyone = list(range(len(usable)))
    best = max(candidates, key=lambda c: f1w(c[3], everyone))
    total = sum(n for _, n in heldout)
    return TuneResult(
        epsilon=float(best[1]),
        min_count=best[2],
        k=k,
        area_scale=best[0],
        train_f1_weighted=f1w(best[3], everyone),
        heldout_f1_weighted=sum(s * n for s, n in heldout) / total if total else float("nan"),
        folds=folds,
        ml_f1_weighted=score(truths, ml_top).f1_weighted,
    )
