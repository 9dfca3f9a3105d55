"""The HTTP service over a real uvicorn server on loopback."""

from __future__ import annotations

import base64
import io
import json

import httpx
import numpy as np
import pytest
from PIL import Image

from perception.depth import encode_depth_png
from tests.conftest import LiveServer, render_box

PROBLEM = "application/problem+json"


@pytest.fixture(scope="module")
def client(live_server: LiveServer) -> httpx.Client:
    with httpx.Client(base_url=live_server.url, timeout=30) as c:
        yield c  # type: ignore[misc]


def _box_detection(**overrides: object) -> tuple[bytes, dict[str, object]]:
    depth, xyxy = render_box(0.06, 0.09, 0.06, 1.2)  # a mug-sized object: 0.0054 m², XS
    spec: dict[str, object] = {
        "ranking": [
            {"label": "rubbish_bin", "score": 0.9},
            {"label": "mug", "score": 0.95},
            {"label": "rubbish_bin", "score": 0.97},
            {"label": "glass", "score": 0.99},
        ],
        "score_kind": "distance",
        "crop_xyxy": list(xyxy),
        "region": "polygon",
        "features": "area",
        "mode": "hard",
        "selection": "always",
    }
    spec.update(overrides)
    return encode_depth_png(depth), spec


def _post(client: httpx.Client, depth: bytes, spec: dict[str, object] | str) -> httpx.Response:
    text = spec if isinstance(spec, str) else json.dumps(spec)
    return client.post(
        "/v1/detections", files={"depth": ("d.png", depth, "image/png")}, data={"detection": text}
    )


def _problem(resp: httpx.Response, status: int, needle: str) -> None:
    assert resp.status_code == status, resp.text
    assert resp.headers["content-type"].startswith(PROBLEM)
    body = resp.json()
    assert body["status"] == status
    assert needle in body["detail"], body


def test_healthz(client: httpx.Client) -> None:
    body = client.get("/healthz").json()
    assert body["status"] == "ok" and body["classes"] == 60


def test_plausible(client: httpx.Client) -> None:
    r = client.get(
        "/v1/plausible", params={"area": "small", "thickness": "thin", "aspect_ratio": "TTW"}
    )
    assert r.status_code == 200
    assert "power_socket" in r.json()["classes"] and "door" not in r.json()["classes"]
    flat = client.get("/v1/plausible", params={"area": "XL", "flat": "true"}).json()["classes"]
    assert "big_screen" in flat and "sofa" not in flat
    assert len(client.get("/v1/plausible").json()["classes"]) == 60
    _problem(client.get("/v1/plausible", params={"area": "huge"}), 422, "query.area")


def test_classes_and_thresholds(client: httpx.Client) -> None:
    classes = client.get("/v1/classes").json()["classes"]
    assert len(classes) == 60 and classes[0]["label"] == "shoes"
    one = client.get("/v1/classes/rubbish_bin").json()
    assert one["admissible"]["area"] == ["medium", "large"]
    _problem(client.get("/v1/classes/teapot"), 404, "teapot")
    th = client.get("/v1/thresholds").json()
    assert [b["lower"] for b in th["area"]["bins"]][1:] == [0.007, 0.05, 0.35, 0.79]


def test_detection_multipart_is_validated_and_explained(client: httpx.Client) -> None:
    depth, spec = _box_detection()
    r = _post(client, depth, spec)
    assert r.status_code == 200, r.text
    body = r.json()
    from app.schemas import DetectionOut

    DetectionOut.model_validate(body)  # the response is what the OpenAPI schema says
    assert body["qualities"]["area"] == "XS"
    assert body["corrected"] is True
    assert [e["label"] for e in body["ranking"]] == ["mug", "glass"]
    assert body["ruled_out"][0]["reason"] == "rubbish_bin: front area XS, admits medium|large"
    assert abs(body["estimate"]["front_area_m2"] - 0.0054) < 0.001
    assert "mug" in body["plausible_classes"]


def test_detection_region_margin_is_per_request(client: httpx.Client) -> None:
    depth, spec = _box_detection()  # a tight mask: the mug reaches its outline everywhere
    no_px = {**spec, "region_margin_px": 0}
    tight = _post(client, depth, {**no_px, "region_margin": 0}).json()["estimate"]
    padded = _post(client, depth, {**no_px, "region_margin": 0.1}).json()["estimate"]
    assert "region_margin_removed" in padded["flags"]
    assert "region_margin_removed" not in tight["flags"]
    assert padded["front_area_m2"] == pytest.approx(tight["front_area_m2"] / 1.2**2, rel=1e-3)
    ringed = _post(client, depth, {**spec, "region_margin": 0, "region_margin_px": 2}).json()
    w, h = tight["width_px"], tight["height_px"]
    share = (1 - 4 / w) * (1 - 4 / h)
    assert ringed["estimate"]["front_area_m2"] == pytest.approx(
        tight["front_area_m2"] * share, rel=1e-3
    )
    _problem(_post(client, depth, {**spec, "region_margin": 1.5}), 422, "region_margin")
    _problem(_post(client, depth, {**spec, "region_margin_px": 500}), 422, "region_margin_px")


def test_detection_json_form(client: httpx.Client) -> None:
    depth, spec = _box_detection(selection="never")
    spec["depth_png_base64"] = base64.b64encode(depth).decode()
    r = client.post("/v1/detections", json=spec)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["corrected"] is False and body["ranking"][0]["label"] == "rubbish_bin"
    assert "never" in body["selection_reason"]


def test_batch(client: httpx.Client) -> None:
    depth, spec = _box_detection()
    spec["depth_png_base64"] = base64.b64encode(depth).decode()
    bad = dict(spec, depth_png_base64=base64.b64encode(b"nope").decode())
    r = client.post("/v1/detections/batch", json={"detections": [spec, bad, spec]})
    assert r.status_code == 200, r.text
    results = r.json()["results"]
    assert [("result" in x and x["result"] is not None) for x in results] == [True, False, True]
    assert results[1]["problem"]["status"] == 422


def _png8() -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.full((20, 20), 7, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


def test_every_bad_input_is_a_precise_4xx(client: httpx.Client) -> None:
    depth, spec = _box_detection()
    _problem(_post(client, b"GIF89a", spec), 422, "not a PNG")
    _problem(_post(client, _png8(), spec), 422, "16-bit")
    _problem(
        _post(client, encode_depth_png(np.zeros((30, 30), np.uint16)), {**spec, "crop_xyxy": None}),
        422,
        "no reading",
    )
    _problem(
        _post(
            client, encode_depth_png(np.ones((500, 700), np.uint16)), {**spec, "crop_xyxy": None}
        ),
        413,
        "pixels",
    )
    _problem(_post(client, depth, "{not json"), 400, "Invalid JSON")
    unknown = {
        **spec,
        "ranking": [{"label": "unicorn", "score": 0.1}, {"label": "teapot", "score": 0.2}],
    }
    r = _post(client, depth, unknown)
    _problem(r, 422, "teapot, unicorn")
    assert r.json()["labels"] == ["teapot", "unicorn"]
    bad_f = {
        **spec,
        "intrinsics": {"fx": 0, "fy": 570, "cx": 314, "cy": 235, "width": 640, "height": 480},
    }
    _problem(_post(client, depth, bad_f), 422, "focal lengths must be positive")
    neg_f = {
        **spec,
        "intrinsics": {"fx": -5, "fy": 570, "cx": 314, "cy": 235, "width": 640, "height": 480},
    }
    _problem(_post(client, depth, neg_f), 422, "focal")
    _problem(_post(client, depth, {**spec, "crop_xyxy": [630, 470, 700, 560]}), 422, "outside")
    r = client.post(
        "/v1/detections",
        files={"mask": ("m.png", _png8(), "image/png")},
        data={"detection": json.dumps(spec)},
    )
    _problem(r, 422, "'depth' part")
    _problem(
        client.post("/v1/detections", content=b"x", headers={"content-type": "text/plain"}),
        415,
        "multipart/form-data",
    )
    big = client.post(
        "/v1/detections", content=b"0" * 2_100_000, headers={"content-type": "application/json"}
    )
    _problem(big, 413, "more than 2000000 bytes")
    _problem(client.post("/v1/detections", json={"ranking": []}), 422, "ranking")


def test_metrics_count_requests_and_corrections(client: httpx.Client) -> None:
    depth, spec = _box_detection()
    assert _post(client, depth, spec).status_code == 200
    text = client.get("/metrics").text
    assert (
        'fitmeasure_http_requests_total{method="POST",route="/v1/detections",status="200"}' in text
    )
    assert 'fitmeasure_detections_total{corrected="true"}' in text
    assert "fitmeasure_http_request_duration_seconds_bucket" in text


def test_openapi_docs(client: httpx.Client) -> None:
    assert client.get("/docs").status_code == 200
    schema = client.get("/openapi.json").json()
    body = schema["paths"]["/v1/detections"]["post"]["requestBody"]["content"]
    assert set(body) == {"multipart/form-data", "application/json"}


def test_missing_ranking_without_matcher_is_a_422(client: httpx.Client) -> None:
    depth, spec = _box_detection()
    del spec["ranking"]
    _problem(_post(client, depth, spec), 422, "send a ranking")
    r = client.post(
        "/v1/detections",
        files={"depth": ("d.png", depth, "image/png"), "rgb": ("c.png", _png8(), "image/png")},
        data={"detection": json.dumps(spec)},
    )
    _problem(r, 422, "no image matcher")


def test_rgb_crop_is_ranked_by_the_matcher(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("torch", reason="the matcher extra is not installed")
    from app.main import create_app
    from app.settings import Settings

    colours = {"mug": (200, 30, 30), "rubbish_bin": (30, 30, 200)}
    for label, colour in colours.items():
        for i in range(2):
            arr = np.full((64, 64, 3), 240, np.uint8)
            arr[10 + i : 54, 16:48] = colour
            (tmp_path / label).mkdir(exist_ok=True)
            Image.fromarray(arr).save(tmp_path / label / f"{i}.png")
    query = io.BytesIO()
    arr = np.full((64, 64, 3), 240, np.uint8)
    arr[12:50, 18:46] = colours["mug"]
    Image.fromarray(arr).save(query, format="PNG")
    settings = Settings(watch_ontology=False, matcher_support_dirs=[tmp_path])
    with LiveServer(create_app(settings)) as server:
        depth, spec = _box_detection(selection="never")
        del spec["ranking"]
        r = httpx.post(
            f"{server.url}/v1/detections",
            files={
                "depth": ("d.png", depth, "image/png"),
                "rgb": ("c.png", query.getvalue(), "image/png"),
            },
            data={"detection": json.dumps(spec)},
            timeout=120,
        )
    assert r.status_code == 200, r.text
    ranking = r.json()["ranking"]
    assert len(ranking) == 4 and {e["label"] for e in ranking} == set(colours)
    assert ranking[0]["label"] == "mug"


def test_detect_command_and_python_client(live_server: LiveServer, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from typer.testing import CliRunner

    from app.cli import app
    from app.client import FitMeasureClient, FitMeasureError

    depth, spec = _box_detection()
    (tmp_path / "d.png").write_bytes(depth)
    (tmp_path / "r.json").write_text(json.dumps({"ranking": spec["ranking"]}))
    x0, y0, x1, y1 = spec["crop_xyxy"]  # type: ignore[misc]
    res = CliRunner().invoke(
        app,
        [
            "detect",
            str(tmp_path / "d.png"),
            "--ranking",
            str(tmp_path / "r.json"),
            "--server",
            live_server.url,
            "--crop",
            str(x0),
            str(y0),
            str(x1),
            str(y1),
        ],
    )
    assert res.exit_code == 0, res.output
    answer = json.loads(res.output)
    assert answer["qualities"]["area"] == "XS"
    with FitMeasureClient(live_server.url) as client:
        assert client.health()["status"] == "ok"
        assert "mug" in client.plausible(area="XS", flat=False)
        with pytest.raises(FitMeasureError) as err:
            client.detect(b"not a png", spec["ranking"])  # type: ignore[arg-type]
        assert err.value.status == 422 and "PNG" in err.value.problem["detail"]
    down = CliRunner().invoke(
        app,
        [
            "detect",
            str(tmp_path / "d.png"),
            "--ranking",
            str(tmp_path / "r.json"),
            "--server",
            "http://127.0.0.1:9",
        ],
    )
    assert down.exit_code == 1 and "cannot reach" in down.output
