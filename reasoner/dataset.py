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
    true_dims_m: tuple[float, float, float] | None = None  # width, height (face seen), depth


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
                    true_dims_m=(
                        (float(true["width"]), float(true["height"]), float(true["depth"]))
                        if true
                        else None
                    ),
                )
            except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
                raise InvalidInput(f"{path}:{lineno}: {exc}") from exc


def _read_lines(path: Path) -> list[str]:
    try:
        return [ln.strip() for ln in path.read_text().splitlines() if ln.strip()]
    except OSError as exc:
        raise InvalidInput(f"cannot read {path}: {exc}") from exc


def read_intrinsics_txt(path: Path) -> dict[str, float]:
    """A 3x3 camera matrix as text (the KMi ``camera-intrinsics.txt``), 640x480 assumed."""
    try:
        vals = [float(v) for v in path.read_text().split()]
    except (OSError, ValueError) as exc:
        raise InvalidInput(f"cannot read intrinsics {path}: {exc}") from exc
    if len(vals) != 9:
        raise InvalidInput(f"{path}: expected a 3x3 matrix, got {len(vals)} numbers")
    return {"fx": vals[0], "fy": vals[4], "cx": vals[2], "cy": vals[5], "width": 640, "height": 480}


def paper_depth_path(image: str) -> str:
    """The published code's depth file for an RGB crop: ``a/b_3.png`` -> ``a/bdepth_3.png``."""
    head, _, tail = image.rpartition("_")
    return f"{head}depth_{tail}" if head else image


def read_paper_layout(
    folder: Path,
    index_to_label: dict[int, str],
    predictions: Path | None = None,
    baseline: str = "k-net",
    allow_pickle: bool = False,
) -> Iterator[Detection]:
    """The layout of the paper's published code (KMi set).

    ``folder`` holds ``test-imgs.txt`` (one RGB crop path per line, relative to ``folder``
    or absolute), ``test-labels.txt`` (class indices), the depth crops beside the images
    (``<name>depth_<n>.png``, millimetres) and optionally ``camera-intrinsics.txt``;
    ``predictions`` is the folder of ``test_predictions_<baseline>.npy``: an ``(N, R, 2)``
    array of (class index, L2 distance) rows, best first. It is read without unpickling
    unless ``allow_pickle`` (only for files you trust).
    """
    import numpy as np

    images = _read_lines(folder / "test-imgs.txt")
    labels = _read_lines(folder / "test-labels.txt")
    if len(images) != len(labels):
        raise InvalidInput(f"{len(images)} test images but {len(labels)} labels in {folder}")
    pred_dir = predictions or folder
    pred_file = pred_dir / f"test_predictions_{baseline}.npy"
    try:
        preds = np.load(pred_file, allow_pickle=allow_pickle)
    except ValueError as exc:
        raise InvalidInput(
            f"{pred_file} holds Python objects; it is only read with --allow-pickle (trusted files)"
        ) from exc
    except OSError as exc:
        raise InvalidInput(f"cannot read {pred_file}: {exc}") from exc
    preds = np.asarray(preds, dtype=float)
    if preds.ndim != 3 or preds.shape[0] != len(images) or preds.shape[2] != 2:
        raise InvalidInput(f"{pred_file}: expected shape ({len(images)}, R, 2), got {preds.shape}")
    intr_path = folder / "camera-intrinsics.txt"
    intrinsics = read_intrinsics_txt(intr_path) if intr_path.exists() else None

    def label_of(value: float | str) -> str:
        try:
            return index_to_label[int(float(value))]
        except (KeyError, ValueError):
            raise InvalidInput(f"class index {value!r} is not in the knowledge base") from None

    for i, (image, lab) in enumerate(zip(images, labels, strict=True)):
        ranking = Ranking.of(((label_of(c), s) for c, s in preds[i]), "distance")
        depth = Path(paper_depth_path(image))
        yield Detection(
            id=str(i),
            depth_path=depth if depth.is_absolute() else folder / depth,
            ranking=ranking,
            intrinsics=intrinsics,
            region="polygon",
            label=label_of(lab),
        )


def read_dataset(
    path: Path, index_to_label: dict[int, str] | None = None, **kwargs: object
) -> Iterator[Detection]:
    """Detections from a ``detections.jsonl`` split or the paper's layout (by what is there)."""
    if path.is_file() or (path / "detections.jsonl").exists():
        return read_jsonl(path)
    if (path / "test-imgs.txt").exists():
        if index_to_label is None:
            raise InvalidInput("the paper's layout needs the class index of the knowledge base")
        return read_paper_layout(path, index_to_label, **kwargs)  # type: ignore[arg-type]
    raise InvalidInput(f"{path}: neither detections.jsonl nor the paper's test-imgs.txt layout")
