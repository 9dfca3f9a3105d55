"""The paper's metrics against small hand-computed cases."""

from __future__ import annotations

import math

import pytest

from reasoner.metrics import hit_at_k, ndcg_at_k, precision_at_k, score


def test_top5_metrics_by_hand() -> None:
    ranking = ["a", "b", "a", "c", "a", "a"]
    assert precision_at_k("a", ranking) == pytest.approx(3 / 5)
    dcg = 1 + 1 / math.log2(4) + 1 / math.log2(6)
    idcg = sum(1 / math.log2(i + 2) for i in range(5))
    assert ndcg_at_k("a", ranking) == pytest.approx(dcg / idcg)
    assert hit_at_k("c", ranking) == 1.0
    assert hit_at_k("d", ranking) == 0.0


def test_top1_precision_recall_f1_by_hand() -> None:
    truths = ["a", "a", "b", "c"]
    rankings = [["a"], ["b"], ["b"], ["b"]]
    s = score(truths, rankings)
    # a: P 1, R 1/2, F1 2/3; b: P 1/3, R 1, F1 1/2; c: P 0, R 0, F1 0
    assert s.top1_acc == pytest.approx(0.5)
    assert s.precision == pytest.approx((1 + 1 / 3 + 0) / 3)
    assert s.recall == pytest.approx((0.5 + 1 + 0) / 3)
    assert s.f1 == pytest.approx((2 / 3 + 0.5 + 0) / 3)
    assert s.precision_weighted == pytest.approx((1 * 2 + 1 / 3 * 1 + 0) / 4)
    assert s.recall_weighted == pytest.approx(0.5)
    assert s.f1_weighted == pytest.approx((2 / 3 * 2 + 0.5 * 1) / 4)
    assert s.p_at_5 == pytest.approx((1 + 0 + 1 + 0) / 5 / 4)
    assert s.hit_at_5 == pytest.approx(0.5)


def test_score_needs_matching_inputs() -> None:
    with pytest.raises(ValueError):
        score(["a"], [])
