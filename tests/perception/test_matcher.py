"""The image matcher on small images made here (torch from the 'matcher' extra)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

torch = pytest.importorskip("torch", reason="the matcher extra is not installed")

from perception.matcher import Matcher, SupportSet, load_rgb, topk_by_class  # noqa: E402
from reasoner.errors import InvalidInput  # noqa: E402

COLOURS = {"red_thing": (220, 30, 30), "blue_thing": (30, 40, 220), "green_thing": (30, 200, 40)}


def _image(path: Path, colour: tuple[int, int, int], seed: int, shape: str) -> None:
    rng = np.random.default_rng(seed)
    arr = np.full((96, 96, 3), 245, np.uint8)
    if shape == "disc":
        yy, xx = np.mgrid[:96, :96]
        arr[(yy - 48) ** 2 + (xx - 48) ** 2 < 30**2] = colour
    else:
        arr[20:76, 30:66] = colour
    arr = np.clip(arr + rng.normal(0, 6, arr.shape), 0, 255).astype(np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(arr).save(path)


@pytest.fixture(scope="module")
def image_sets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("images")
    for split, seeds in (("support", (1, 2)), ("train", (3, 4)), ("val", (5,))):
        for label, colour in COLOURS.items():
            for s in seeds:
                _image(root / split / label / f"{s}.png", colour, s, "disc" if s % 2 else "bar")
    return {k: root / k for k in ("support", "train", "val")}


def test_baseline_ranks_every_support_image_by_distance(
    image_sets: dict[str, Path], tmp_path: Path
) -> None:
    support = SupportSet.from_dirs([image_sets["support"]])
    assert len(support.paths) == 6
    m = Matcher.baseline()
    emb = m.support_embeddings(support, cache_dir=tmp_path)
    assert emb.shape == (6, 1280)
    assert np.allclose(np.linalg.norm(emb, axis=1), 1.0, atol=1e-5)
    queries, labels = (
        SupportSet.from_dirs([image_sets["val"]]).paths,
        SupportSet.from_dirs([image_sets["val"]]).labels,
    )
    rankings = m.rank([load_rgb(p) for p in queries], support, emb)
    assert all(len(r) == 6 for r in rankings)
    assert all([e["score"] for e in r] == sorted(e["score"] for e in r) for r in rankings)
    assert topk_by_class(rankings, labels, 1) == 1.0  # colour alone separates these
    assert topk_by_class(rankings, labels, 3) == 1.0


def test_support_embeddings_are_cached(image_sets: dict[str, Path], tmp_path: Path) -> None:
    support = SupportSet.from_dirs([image_sets["support"]])
    m = Matcher.baseline()
    first = m.support_embeddings(support, cache_dir=tmp_path)
    cached = list(tmp_path.glob("support-*.npy"))
    assert len(cached) == 1
    np.save(cached[0], first * 0 + 0.5)  # a cache hit returns what is on disk
    assert np.allclose(m.support_embeddings(support, cache_dir=tmp_path), 0.5)


def test_smoke_training_writes_a_usable_checkpoint(
    image_sets: dict[str, Path], tmp_path: Path
) -> None:
    from perception.nets import TrainConfig, train

    out = tmp_path / "knet.pt"
    reports = train(
        [image_sets["support"]],
        image_sets["train"],
        image_sets["val"],
        out,
        TrainConfig(kind="knet", epochs=2, patience=2, batch_size=4, image_size=64),
    )
    assert 1 <= len(reports) <= 2 and all(np.isfinite(r.val_loss) for r in reports)
    assert out.exists()
    m = Matcher.from_checkpoint(out)
    support = SupportSet.from_dirs([image_sets["support"]])
    emb = m.support_embeddings(support, cache_dir=tmp_path)
    ranking = m.rank([load_rgb(support.paths[0])], support, emb)[0]
    assert len(ranking) == 6


def test_resnet50_loads_a_torchvision_style_state_dict(tmp_path: Path) -> None:
    from perception.resnet import build_resnet50, resnet50_features

    ckpt = tmp_path / "r50.pth"
    torch.save(build_resnet50().state_dict(), ckpt)
    net = resnet50_features(ckpt).eval()
    with torch.inference_mode():
        assert net(torch.zeros(1, 3, 64, 64)).shape == (1, 2048)
    (tmp_path / "bad.pth").write_bytes(b"not a checkpoint")
    with pytest.raises(InvalidInput):
        resnet50_features(tmp_path / "bad.pth")


def test_bad_support_dir() -> None:
    with pytest.raises(InvalidInput, match="does not exist"):
        SupportSet.from_dirs([Path("/nonexistent")])
