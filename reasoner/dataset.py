"""Evaluation datasets: the ``detections.jsonl`` format (``shared/bench/README.md``)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from reasoner.errors import InvalidInput
from reasoner.ranking import Ranking


@dataclass(frozen=True)
class Detection:
    """One detection of a dataset: what a pipeline may use, plus the truth."""

    id: str
    depth_path: Path
    ranking: Ranking
    depth_scale: float = 1000.0
    intrinsics: dict[str, float] | None = None
    crop_xyxy: tuple[int, int, int, int] | None = None
    region: str = "polygon"
    mask_path: Path | None = None
    label: str | None = None
    true_front_area_m2: float | None = None
    true_depth_m: float | None = None


def read_jsonl(folder: Path) -> Iterator[Detection]:
    """Detections of a split folder holding ``detections.jsonl`` and its depth crops."""
    path = folder / "detections.jsonl" if folder.is_dir() else folder
    root = path.parent
    try:
        fh = path.open()
    except OSError as exc:
        raise InvalidInput(f"cannot read {path}: {exc}") from exc
    with fh:
        for lineno, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                ranking = Ranking.of(
                    ((e["label"], e["score"]) for e in row["ranking"]),
                    row.get("score_kind", "distance"),
                )
                true = row.get("true_dims_m") or {}
                crop = row.get("crop_xyxy")
                yield Detection(
                    id=str(row["id"]),
                    depth_path=root / row["depth"],
                    ranking=ranking,
                    depth_scale=float(row.get("depth_scale", 1000.0)),
                    intrinsics=row.get("intrinsics"),
                    crop_xyxy=tuple(int(v) for v in crop) if crop else None,  # type: ignore[arg-type]
                    region=row.get("region", "polygon"),
                    mask_path=root / row["mask"] if row.get("mask") else None,
                    label=row.get("label"),
                    true_front_area_m2=row.get("true_front_area_m2"),
                    true_depth_m=true.get("depth"),
                )
            except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
                raise InvalidInput(f"{path}:{lineno}: {exc}") from exc
