"""Figures (PNG or SVG by the file's suffix); matplotlib is imported on use."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from perception.size import explain_crop, prepare_crop
from reasoner.kb import FEATURE_CODES, KnowledgeBase
from reasoner.qualities import Feature


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def size_plane(kb: KnowledgeBase, out: Path) -> None:
    """The paper's Figure 1: classes on the plane of admissible front area x thickness.

    Each class spans the admissible bins it lists (a rectangle in bin space) and is labelled
    at its centre; labels of classes sharing a centre are stacked.
    """
    plt = _pyplot()
    areas, thick = FEATURE_CODES[Feature.AREA], FEATURE_CODES[Feature.THICKNESS]
    fig, ax = plt.subplots(figsize=(13, 9))
    stacks: Counter[tuple[float, float]] = Counter()
    cmap = plt.get_cmap("tab20")
    for n, label in enumerate(kb.labels):
        cls = kb.classes[label]
        xs = [areas.index(c) for c in cls.admissible_codes(Feature.AREA)]
        ys = [thick.index(c) for c in cls.admissible_codes(Feature.THICKNESS)]
        x0, x1, y0, y1 = min(xs) - 0.45, max(xs) + 0.45, min(ys) - 0.45, max(ys) + 0.45
        colour = cmap(n % 20)
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, color=colour, alpha=0.06))
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        k = stacks[(cx, cy)]
        stacks[(cx, cy)] += 1
        ax.text(
            cx,
            cy + 0.42 - 0.09 * k,
            label.replace("_", " "),
            ha="center",
            va="top",
            fontsize=7,
            color=colour,
        )
    ax.set_xticks(range(len(areas)), [f"{a}" for a in areas])
    ax.set_yticks(range(len(thick)), list(thick))
    ax.set_xlim(-0.5, len(areas) - 0.5)
    ax.set_ylim(-0.5, len(thick) - 0.5)
    edges_a = [b.upper for b in kb.thresholds.area[:-1]]
    edges_t = [b.upper for b in kb.thresholds.thickness[:-1]]
    ax.set_xlabel(f"front area (bins at {', '.join(f'{e:g}' for e in edges_a)} m²)")
    ax.set_ylabel(f"thickness (bins at {', '.join(f'{e:g}' for e in edges_t)} m)")
    ax.set_title(f"Admissible sizes of {len(kb.classes)} classes ({Path(kb.source).name})")
    for i in range(len(areas) - 1):
        ax.axvline(i + 0.5, color="grey", lw=0.5)
    for i in range(len(thick) - 1):
        ax.axhline(i + 0.5, color="grey", lw=0.5)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def detection(
    depth: np.ndarray,
    out: Path,
    title: str,
    **crop_args: Any,
) -> None:
    """A depth crop beside its object's point cloud and the estimated box."""
    plt = _pyplot()
    crop = prepare_crop(depth, **crop_args)
    est, obj, box = explain_crop(crop)
    fig = plt.figure(figsize=(12, 5.5))
    ax0 = fig.add_subplot(1, 2, 1)
    shown = np.where(crop.valid, crop.z, np.nan)
    im = ax0.imshow(shown, cmap="viridis")
    fig.colorbar(im, ax=ax0, label="depth (m)")
    ax0.set_title(f"{title}: depth crop {crop.z.shape[1]}x{crop.z.shape[0]}")
    ax1 = fig.add_subplot(1, 2, 2, projection="3d")
    step = max(1, len(obj) // 4000)
    p = obj[::step]
    ax1.scatter(p[:, 0], p[:, 2], -p[:, 1], s=1, c=p[:, 2], cmap="viridis")
    c = box.corners()
    for i in range(8):
        for j in range(i + 1, 8):
            if bin(i ^ j).count("1") == 1:  # corners differing in one axis share an edge
                ax1.plot(
                    *zip(*[(c[k, 0], c[k, 2], -c[k, 1]) for k in (i, j)], strict=True), color="red"
                )
    ax1.set_xlabel("x (m)")
    ax1.set_ylabel("z (m)")
    ax1.set_zlabel("up (m)")
    dims = " x ".join(f"{d:.2f}" for d in est.dims_m)
    ax1.set_title(f"{est.points_used}/{est.points_total} points, box {dims} m")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)


def confusion(
    truths: Sequence[str], before: Sequence[str], after: Sequence[str], out: Path, top: int = 25
) -> None:
    """Per-class top-1 confusion before and after validation (the ``top`` commonest classes)."""
    plt = _pyplot()
    classes = [c for c, _ in Counter(truths).most_common(top)]
    index = {c: i for i, c in enumerate(classes)}
    fig, axes = plt.subplots(1, 2, figsize=(16, 8))
    for ax, preds, name in ((axes[0], before, "ML ranking"), (axes[1], after, "validated")):
        m = np.zeros((len(classes), len(classes) + 1))
        for t, p in zip(truths, preds, strict=True):
            if t in index:
                m[index[t], index.get(p, len(classes))] += 1
        m /= np.maximum(m.sum(axis=1, keepdims=True), 1)
        ax.imshow(m, cmap="Blues", vmin=0, vmax=1)
        acc = sum(t == p for t, p in zip(truths, preds, strict=True)) / len(truths)
        ax.set_title(f"{name}: top-1 accuracy {acc:.3f}")
        ax.set_yticks(range(len(classes)), classes, fontsize=7)
        ax.set_xticks(range(len(classes) + 1), [*classes, "other"], rotation=90, fontsize=7)
        ax.set_xlabel("predicted")
        ax.set_ylabel("true")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
