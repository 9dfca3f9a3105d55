"""The ``fitmeasure`` command on tiny datasets made here, in both dataset layouts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from app.cli import app
from perception.depth import encode_depth_png
from reasoner.kb import KnowledgeBase
from tests.conftest import render_box

runner = CliRunner()

# (label, (w, h, d) metres, distance, ranking best first)
OBJECTS = [
    ("mug", (0.06, 0.09, 0.06), 1.2, ["rubbish_bin", "mug", "rubbish_bin", "glass", "mug"]),
    ("rubbish_bin", (0.35, 0.5, 0.35), 2.0, ["mug", "rubbish_bin", "mug", "rubbish_bin", "glass"]),
    ("door", (0.9, 2.0, 0.05), 3.5, ["door", "door", "door", "whiteboard", "door"]),
    ("keyboard", (0.36, 0.12, 0.03), 1.5, ["laptop", "keyboard", "keyboard", "laptop", "mouse"]),
]


def _ranking(labels: list[str]) -> list[dict[str, object]]:
    return [{"label": lb, "score": round(0.9 + 0.01 * i, 3)} for i, lb in enumerate(labels)]


@pytest.fixture()
def jsonl_dataset(tmp_path: Path) -> Path:
    root = tmp_path / "split"
    (root / "depth").mkdir(parents=True)
    lines = []
    for i, (label, (w, h, d), dist, ranking) in enumerate(OBJECTS):
        depth, xyxy = render_box(w, h, d, dist)
        (root / "depth" / f"{i}.png").write_bytes(encode_depth_png(depth))
        lines.append(
            {
                "id": f"d{i}",
                "label": label,
                "depth": f"depth/{i}.png",
                "depth_scale": 1000.0,
                "crop_xyxy": list(xyxy),
                "region": "polygon",
                "ranking": _ranking(ranking),
                "score_kind": "distance",
                "true_dims_m": {"width": w, "height": h, "depth": d},
                "true_front_area_m2": w * h,
            }
        )
    (root / "detections.jsonl").write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    return root


@pytest.fixture()
def paper_dataset(tmp_path: Path, kb: KnowledgeBase) -> Path:
    root = tmp_path / "paper"
    (root / "test-imgs").mkdir(parents=True)
    index = {c.label: c.index for c in kb.classes.values()}
    imgs, labels, preds = [], [], []
    for i, (label, (w, h, d), dist, ranking) in enumerate(OBJECTS):
        depth, _ = render_box(w, h, d, dist)
        (root / "test-imgs" / f"scene_{i}.png").write_bytes(b"rgb not needed")
        (root / "test-imgs" / f"scenedepth_{i}.png").write_bytes(encode_depth_png(depth))
        imgs.append(f"test-imgs/scene_{i}.png")
        labels.append(str(index[label]))
        preds.append([[index[lb], 0.9 + 0.01 * j] for j, lb in enumerate(ranking)])
    (root / "test-imgs.txt").write_text("\n".join(imgs) + "\n")
    (root / "test-labels.txt").write_text("\n".join(labels) + "\n")
    np.save(root / "test_predictions_k-net.npy", np.array(preds, dtype=float))
    return root


def test_evaluate_writes_consistent_json_and_predictions(
    jsonl_dataset: Path, tmp_path: Path
) -> None:
    out_json, out_pred = tmp_path / "eval.json", tmp_path / "pred.jsonl"
    res = runner.invoke(
        app,
        [
            "evaluate",
            str(jsonl_dataset),
            "--features",
            "area",
            "--mode",
            "hard",
            "--scenario",
            "worst",
            "--json",
            str(out_json),
            "--predictions",
            str(out_pred),
            "--workers",
            "1",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "Scenario 'best'" in res.output and "size (4 detections" in res.output
    doc = json.loads(out_json.read_text())
    preds = [json.loads(line) for line in out_pred.read_text().splitlines()]
    assert [p["id"] for p in preds] == ["d0", "d1", "d2", "d3"]
    truth = [o[0] for o in OBJECTS]
    top1 = [p["ranking"][0]["label"] for p in preds]
    assert top1 == truth  # size fixes the mug and the rubbish bin
    assert doc["chosen"]["top1_acc"] == pytest.approx(
        sum(t == p for t, p in zip(truth, top1, strict=True)) / 4
    )
    assert doc["ml"]["top1_acc"] == pytest.approx(0.25)
    assert all(p["corrected"] for p in preds)
    assert preds[0]["qualities"]["area"] == "XS"
    assert {"top1_acc", "f1_weighted", "ndcg@5", "hit@5"} <= set(doc["rows"][0])
    assert len(doc["rows"]) == 1 + 5 * 3 * 2


def test_evaluate_reads_the_papers_layout(paper_dataset: Path) -> None:
    res = runner.invoke(
        app,
        [
            "evaluate",
            str(paper_dataset),
            "--no-tables",
            "--features",
            "area",
            "--mode",
            "hard",
            "--scenario",
            "worst",
            "--workers",
            "1",
        ],
    )
    assert res.exit_code == 0, res.output
    assert "ML ranking | - | 0.250" in res.output
    assert "weighted F1 1.000" in res.output


def test_paper_layout_refuses_pickles(paper_dataset: Path) -> None:
    np.save(
        paper_dataset / "test_predictions_k-net.npy",
        np.array([{"a": 1}], dtype=object),
        allow_pickle=True,
    )
    res = runner.invoke(app, ["evaluate", str(paper_dataset), "--no-tables"])
    assert res.exit_code == 1
    assert "allow-pickle" in res.output


def test_estimate_one_crop_and_a_dataset(jsonl_dataset: Path, tmp_path: Path) -> None:
    res = runner.invoke(app, ["estimate", str(jsonl_dataset / "depth" / "2.png"), "--json"])
    assert res.exit_code == 0, res.output
    est = json.loads(res.output)
    assert est["dims_m"][0] == pytest.approx(2.0, rel=0.08)
    out = tmp_path / "est.jsonl"
    (jsonl_dataset / "depth" / "3.png").write_bytes(b"broken")
    res = runner.invoke(
        app, ["estimate", "--dataset", str(jsonl_dataset), "--out", str(out), "--workers", "1"]
    )
    assert res.exit_code == 0, res.output
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert [("estimate" in r, "error" in r) for r in rows] == [(True, False)] * 3 + [(False, True)]
    assert "not a PNG" in rows[3]["error"]


def test_estimate_priors_are_options(jsonl_dataset: Path) -> None:
    crop = str(jsonl_dataset / "depth" / "2.png")  # a tight mask: the door reaches its outline
    no_px = ["--polygon-margin-px", "0", "--json"]
    tight = ["--polygon-margin", "0", "--truncation", "0", *no_px]
    raw = json.loads(runner.invoke(app, ["estimate", crop, *tight]).output)
    padded = json.loads(
        runner.invoke(app, ["estimate", crop, "--polygon-margin", "0.1", *no_px]).output
    )
    assert "region_margin_removed" in padded["flags"]
    assert "region_margin_removed" not in raw["flags"]
    assert padded["front_area_m2"] == pytest.approx(raw["front_area_m2"] / 1.2**2, rel=1e-3)
    # a margin in pixels comes off the region's pixels on both sides of both axes
    ring = ["--polygon-margin", "0", "--polygon-margin-px", "3", "--json"]
    ringed = json.loads(runner.invoke(app, ["estimate", crop, *ring]).output)
    w, h = raw["width_px"], raw["height_px"]
    share = (1 - 6 / w) * (1 - 6 / h)
    assert ringed["front_area_m2"] == pytest.approx(raw["front_area_m2"] * share, rel=1e-3)
    res = runner.invoke(app, ["estimate", crop, "--bbox-margin", "2"])
    assert res.exit_code == 2 and "bbox_margin" in res.output


def test_estimate_errors_exit_non_zero(tmp_path: Path) -> None:
    bad = tmp_path / "x.png"
    bad.write_bytes(b"nope")
    res = runner.invoke(app, ["estimate", str(bad)])
    assert res.exit_code == 1 and "not a PNG" in res.output


def test_plausible_command() -> None:
    res = runner.invoke(
        app,
        ["plausible", "--area", "small", "--thickness", "thin", "--aspect-ratio", "TTW", "--json"],
    )
    assert res.exit_code == 0, res.output
    assert "power_socket" in json.loads(res.output)["classes"]
    res = runner.invoke(app, ["plausible", "--area", "tiny"])
    assert res.exit_code == 2


def test_tune_reports_held_out_score(jsonl_dataset: Path, tmp_path: Path) -> None:
    env = tmp_path / "tuned.env"
    res = runner.invoke(
        app,
        [
            "tune",
            str(jsonl_dataset),
            "--folds",
            "2",
            "--features",
            "area",
            "--mode",
            "hard",
            "--write-env",
            str(env),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "held out" in res.output
    assert "FITMEASURE_EPSILON=" in env.read_text()


def test_plots(jsonl_dataset: Path, tmp_path: Path) -> None:
    for args, name in (
        (["plot", "size-plane"], "plane.png"),
        (["plot", "detection", str(jsonl_dataset), "d2"], "det.svg"),
        (["plot", "confusion", str(jsonl_dataset)], "conf.png"),
    ):
        out = tmp_path / name
        res = runner.invoke(app, [*args, "--out", str(out)])
        assert res.exit_code == 0, res.output
        head = out.read_bytes()[:200]
        assert head.startswith(b"\x89PNG") or b"<svg" in head or b"<?xml" in head


def test_ontology_build_and_check(tmp_path: Path) -> None:
    from tests.conftest import KMI

    out = tmp_path / "arc.ttl"
    res = runner.invoke(
        app,
        [
            "ontology",
            "build",
            str(KMI / "arc_obj_catalogue_multiview.json"),
            "-o",
            str(out),
            "--iri",
            "https://w3id.org/fit-to-measure/arc",
            "--prefix",
            "arc",
        ],
    )
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["ontology", "check", str(out), "--skip-reasoner"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(
        app,
        [
            "ontology",
            "check",
            str(out),
            "--skip-reasoner",
            "--catalogue",
            str(KMI / "KMi_obj_catalogue.json"),
        ],
    )
    assert res.exit_code == 1 and "mismatches" in res.output
