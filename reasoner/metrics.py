"""The paper's evaluation metrics (Section 5).

Top-1: accuracy, and precision, recall, F1 over classes, unweighted (macro) and weighted by
class support; the classes are those that occur as truth or as prediction, and a class
never predicted has precision 0 (scikit-learn's ``zero_division=0``). Top-5, over the
image-level ranking (one entry per support image, labels repeat): P@5 = hits among the
first five entries / 5; nDCG@5 with binary relevance and the ideal DCG of five hits;
hit ratio = the right label within the first five entries.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

K = 5
_IDCG = sum(1.0 / math.log2(i + 2) for i in range(K))


@dataclass(frozen=True)
class Scores:
    n: int
    top1_acc: float
    precision: float
    recall: float
    f1: float
    precision_weighted: float
    recall_weighted: float
    f1_weighted: float
    p_at_5: float
    ndcg_at_5: float
    hit_at_5: float

    def as_dict(self) -> dict[str, float | int]:
        return {
            "n": self.n,
            "top1_acc": self.top1_acc,
            "precision": self.precision,
            "recall": self.recall,
            "f1": self.f1,
            "precision_weighted": self.precision_weighted,
            "recall_weighted": self.recall_weighted,
            "f1_weighted": self.f1_weighted,
            "p@5": self.p_at_5,
            "ndcg@5": self.ndcg_at_5,
            "hit@5": self.hit_at_5,
        }


def precision_at_k(truth: str, ranking: Sequence[str], k: int = K) -> float:
    return sum(1 for lb in ranking[:k] if lb == truth) / k


def ndcg_at_k(truth: str, ranking: Sequence[str], k: int = K) -> float:
    dcg = sum(1.0 / math.log2(i + 2) for i, lb in enumerate(ranking[:k]) if lb == truth)
    idcg = sum(1.0 / math.log2(i + 2) for i in range(k))
    return dcg / idcg


def hit_at_k(truth: str, ranking: Sequence[str], k: int = K) -> float:
    return 1.0 if truth in ranking[:k] else 0.0


def score(truths: Sequence[str], rankings: Sequence[Sequence[str]]) -> Scores:
    """All metrics for ``truths[i]`` against ``rankings[i]`` (labels, best first)."""
    if len(truths) != len(rankings) or not truths:
        raise ValueError("need one non-empty ranking per truth, and at least one")
    preds = [r[0] for r in rankings]
    n = len(truths)
    support = Counter(truths)
    predicted = Counter(preds)
    correct = Counter(t for t, p in zip(truths, preds, strict=True) if t == p)
    classes = sorted(set(truths) | set(preds))
    p_c, r_c, f_c = {}, {}, {}
    for c in classes:
        p = correct[c] / predicted[c] if predicted[c] else 0.0
        r = correct[c] / support[c] if support[c] else 0.0
        p_c[c], r_c[c] = p, r
        f_c[c] = 2 * p * r / (p + r) if p + r else 0.0
    m = len(classes)
    return Scores(
        n=n,
        top1_acc=sum(correct.values()) / n,
        precision=sum(p_c.values()) / m,
        recall=sum(r_c.values()) / m,
        f1=sum(f_c.values()) / m,
        precision_weighted=sum(p_c[c] * support[c] for c in classes) / n,
        recall_weighted=sum(r_c[c] * support[c] for c in classes) / n,
        f1_weighted=sum(f_c[c] * support[c] for c in classes) / n,
        p_at_5=sum(precision_at_k(t, r) for t, r in zip(truths, rankings, strict=True)) / n,
        ndcg_at_5=sum(ndcg_at_k(t, r) for t, r in zip(truths, rankings, strict=True)) / n,
        hit_at_5=sum(hit_at_k(t, r) for t, r in zip(truths, rankings, strict=True)) / n,
    )
