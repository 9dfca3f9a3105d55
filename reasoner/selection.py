"""Prediction selection: whether a ranking should be corrected (the paper's checkpoint).

The paper leaves a ranking alone when its top-1 score is better than ε and the top-1 class
fills at least i of the top K entries (ε = 0.04, i = 3, K = 5 for its K-net distances).
The evaluation scenarios ``best`` (correct exactly the wrong top-1s, which needs the truth)
and ``worst`` (correct everything) bound what selection can achieve.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from reasoner.errors import InvalidInput
from reasoner.ranking import Ranking


class Scenario(StrEnum):
    SELECTED = "selected"
    BEST = "best"
    WORST = "worst"


@dataclass(frozen=True, slots=True)
class SelectionRule:
    """``policy`` is ``rule`` (ε, i, K), ``always`` (correct every ranking) or ``never``."""

    epsilon: float = 0.85
    min_count: int = 3
    k: int = 5
    policy: str = "rule"

    def __post_init__(self) -> None:
        if self.policy not in ("rule", "always", "never"):
            raise InvalidInput(
                f"selection policy must be rule, always or never, not {self.policy!r}"
            )
        if self.k < 1 or self.min_count < 1:
            raise InvalidInput("selection k and min_count must be at least 1")
        if self.min_count > self.k:
            raise InvalidInput(f"selection min_count {self.min_count} exceeds k {self.k}")


@dataclass(frozen=True, slots=True)
class Decision:
    correct: bool
    reason: str


def decide(ranking: Ranking, rule: SelectionRule) -> Decision:
    """Whether to run ``ranking`` through the size reasoner, and why."""
    if rule.policy == "always":
        return Decision(True, "selection is 'always': every ranking is validated")
    if rule.policy == "never":
        return Decision(False, "selection is 'never': the ML ranking is kept")
    top = ranking.top1
    count = sum(1 for e in ranking.entries[: rule.k] if e.label == top.label)
    sharper = "below" if ranking.score_kind == "distance" else "above"
    confident = ranking.is_better(top.score, rule.epsilon)
    if confident and count >= rule.min_count:
        return Decision(
            False,
            f"kept: top-1 {top.label} scores {top.score:.4g}, {sharper} epsilon {rule.epsilon:g}, "
            f"and fills {count} of the top {rule.k} (at least {rule.min_count})",
        )
    why = []
    if not confident:
        why.append(
            f"top-1 {top.label} scores {top.score:.4g}, not {sharper} epsilon {rule.epsilon:g}"
        )
    if count < rule.min_count:
        why.append(f"{top.label} fills only {count} of the top {rule.k} (needs {rule.min_count})")
    return Decision(True, "corrected: " + "; ".join(why))


def decide_scenario(
    ranking: Ranking, scenario: Scenario, rule: SelectionRule, truth: str | None = None
) -> Decision:
    """:func:`decide` under an evaluation scenario (``best`` needs ``truth``)."""
    if scenario is Scenario.WORST:
        return Decision(True, "scenario 'worst': every ranking is validated")
    if scenario is Scenario.BEST:
        if truth is None:
            raise InvalidInput("scenario 'best' needs the true label")
        wrong = ranking.top1.label != truth
        return Decision(wrong, f"scenario 'best': top-1 is {'wrong' if wrong else 'right'}")
    return decide(ranking, rule)
