"""N-net and K-net (Zeng et al., the paper's Section 4.2): two-branch metric learning.

Two branches with unshared weights, both initialised from the ImageNet-pretrained backbone:
one embeds robot images (anchors), the other support images (positives, negatives). N-net
minimises a triplet loss; K-net adds a softmax classification loss over the known classes on
the support branch's embedding of the positive. Triplets as the paper forms them: each anchor
with its most similar positive (same class) and its hardest negative (the most similar support
image of another class), similarity measured with the pretrained embeddings.

Training on the CPU is slow (EfficientNet-Lite0 at 224 px: seconds per batch of 16 triplets),
so the command has early stopping, checkpoints every improvement and a progress callback.
"""

from __future__ import annotations

import copy
import json
import math
import pickle
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from perception.matcher import Matcher, SupportSet, _torch, build_backbone, load_rgb
from reasoner.errors import InvalidInput


@dataclass(frozen=True)
class TrainConfig:
    kind: str = "knet"  # knet or nnet
    epochs: int = 30
    patience: int = 5
    batch_size: int = 16
    lr: float = 1e-4  # both branches
    head_lr: float = 1e-3  # K-net's classifier, which starts from scratch
    margin: float = 0.3
    class_weight: float = 1.0  # K-net: weight of the classification loss
    image_size: int = 224
    arch: str = "efficientnet-lite0"
    seed: int = 0


@dataclass(frozen=True)
class EpochReport:
    epoch: int
    train_loss: float
    val_loss: float
    seconds: float
    improved: bool


def mine_triplets(
    anchors: np.ndarray,
    anchor_labels: Sequence[str],
    support: np.ndarray,
    support_labels: Sequence[str],
) -> list[tuple[int, int, int]]:
    """(anchor, positive, negative) indices: most similar positive, hardest negative.

    ``anchors`` ``(A, D)`` and ``support`` ``(S, D)`` are L2-normalised embeddings.
    """
    sim = anchors @ support.T
    labels = np.asarray(support_labels)
    triplets = []
    for i, lab in enumerate(anchor_labels):
        same = labels == lab
        if not same.any() or same.all():
            continue
        pos = int(np.argmax(np.where(same, sim[i], -np.inf)))
        neg = int(np.argmax(np.where(~same, sim[i], -np.inf)))
        triplets.append((i, pos, neg))
    return triplets


class TwoBranch:
    """Query (robot) and support branches, and K-net's classifier."""

    def __init__(self, backbone: Any, classes: Sequence[str], kind: str) -> None:
        torch = _torch()
        self.query = backbone
        self.support = copy.deepcopy(backbone)
        self.classes = list(classes)
        self.kind = kind
        self.head = torch.nn.Linear(backbone.dim, len(classes)) if kind == "knet" else None

    def param_groups(self, cfg: TrainConfig) -> list[dict[str, Any]]:
        groups = [
            {
                "params": list(self.query.parameters()) + list(self.support.parameters()),
                "lr": cfg.lr,
            }
        ]
        if self.head is not None:
            groups.append({"params": list(self.head.parameters()), "lr": cfg.head_lr})
        return groups

    def train(self, mode: bool = True) -> None:
        for m in (self.query, self.support, self.head):
            if m is not None:
                m.train(mode)

    def state(self) -> dict[str, Any]:
        return {
            "query": self.query.state_dict(),
            "support": self.support.state_dict(),
            "head": self.head.state_dict() if self.head is not None else {},
        }


def _loss(net: TwoBranch, batch: Any, cfg: TrainConfig) -> Any:
    torch = _torch()
    f = torch.nn.functional
    a, p, n, y = batch
    ea = f.normalize(net.query(a), dim=1)
    ep = f.normalize(net.support(p), dim=1)
    en = f.normalize(net.support(n), dim=1)
    loss = f.triplet_margin_loss(ea, ep, en, margin=cfg.margin)
    if net.head is not None:
        loss = loss + cfg.class_weight * f.cross_entropy(net.head(ep), y)
    return loss


def _batches(
    triplets: list[tuple[int, int, int]],
    anchors: list[np.ndarray],
    support: list[np.ndarray],
    support_labels: Sequence[str],
    classes: list[str],
    size: int,
    rng: np.random.Generator | None,
) -> Any:
    torch = _torch()
    order = rng.permutation(len(triplets)) if rng is not None else np.arange(len(triplets))
    index = {c: i for i, c in enumerate(classes)}
    for s in range(0, len(order), size):
        chunk = [triplets[i] for i in order[s : s + size]]
        yield (
            torch.from_numpy(np.stack([anchors[a] for a, _, _ in chunk])),
            torch.from_numpy(np.stack([support[p] for _, p, _ in chunk])),
            torch.from_numpy(np.stack([support[n] for _, _, n in chunk])),
            torch.tensor([index[support_labels[p]] for _, p, _ in chunk]),
        )


def train(
    support_dirs: Sequence[Path],
    train_dir: Path,
    val_dir: Path,
    out: Path,
    cfg: TrainConfig,
    progress: Callable[[EpochReport], None] | None = None,
) -> list[EpochReport]:
    """Train N-net or K-net; the best epoch (lowest validation loss) is saved to ``out``."""
    if cfg.kind not in ("knet", "nnet"):
        raise InvalidInput(f"kind must be knet or nnet, not {cfg.kind!r}")
    torch = _torch()
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    support = SupportSet.from_dirs(support_dirs)
    tr = SupportSet.from_dirs([train_dir])
    va = SupportSet.from_dirs([val_dir])
    classes = sorted(set(support.labels))
    sup_imgs = [load_rgb(p, cfg.image_size) for p in support.paths]
    tr_imgs = [load_rgb(p, cfg.image_size) for p in tr.paths]
    va_imgs = [load_rgb(p, cfg.image_size) for p in va.paths]
    base = build_backbone(arch=cfg.arch)
    baseline = Matcher(base, base, "mining")
    sup_e = baseline.embed(sup_imgs)
    tr_t = mine_triplets(baseline.embed(tr_imgs), tr.labels, sup_e, support.labels)
    va_t = mine_triplets(baseline.embed(va_imgs), va.labels, sup_e, support.labels)
    if not tr_t or not va_t:
        raise InvalidInput("no triplets: each class needs support images and other classes")
    net = TwoBranch(base, classes, cfg.kind)
    opt = torch.optim.Adam(net.param_groups(cfg))
    best, stale, reports = math.inf, 0, []
    for epoch in range(1, cfg.epochs + 1):
        t0 = time.perf_counter()
        net.train(True)
        total = 0.0
        for batch in _batches(
            tr_t, tr_imgs, sup_imgs, support.labels, classes, cfg.batch_size, rng
        ):
            opt.zero_grad()
            loss = _loss(net, batch, cfg)
            loss.backward()
            opt.step()
            total += loss.item() * len(batch[0])
        net.train(False)
        with torch.inference_mode():
            val = sum(
                float(_loss(net, b, cfg)) * len(b[0])
                for b in _batches(
                    va_t, va_imgs, sup_imgs, support.labels, classes, cfg.batch_size, None
                )
            ) / len(va_t)
        improved = val < best
        if improved:
            best, stale = val, 0
            save(out, net, cfg, {"epoch": epoch, "val_loss": val})
        else:
            stale += 1
        report = EpochReport(epoch, total / len(tr_t), val, time.perf_counter() - t0, improved)
        reports.append(report)
        if progress:
            progress(report)
        if stale >= cfg.patience:
            break
    return reports


def save(path: Path, net: TwoBranch, cfg: TrainConfig, extra: dict[str, Any]) -> None:
    torch = _torch()
    meta = {"config": asdict(cfg), "classes": net.classes, **extra}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    torch.save({"meta": json.dumps(meta), **net.state()}, tmp)
    tmp.replace(path)


def load_two_branch(path: Path) -> tuple[Any, Any, str]:
    """The query and support branches of a checkpoint (tensors only: no unpickling)."""
    torch = _torch()
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
        meta = json.loads(ckpt["meta"])
    except (OSError, RuntimeError, KeyError, ValueError, pickle.UnpicklingError) as exc:
        raise InvalidInput(f"{path} is not a matcher checkpoint: {exc}") from None
    cfg = TrainConfig(**meta["config"])
    query = build_backbone(arch=cfg.arch)
    support = copy.deepcopy(query)
    query.load_state_dict(ckpt["query"])
    support.load_state_dict(ckpt["support"])
    digest = f"{cfg.kind}-{meta.get('epoch', 0)}-{path.stat().st_mtime_ns}"
    return query, support, digest
