"""Shared fixtures: the bundled knowledge base, synthetic depth crops, a live server."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import uvicorn

from ontology import KMI_ONTOLOGY
from perception.camera import KMI_ASTRA, Intrinsics
from reasoner.kb import KnowledgeBase

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
KMI = SHARED / "kmi"
BENCH = SHARED / "bench" / "kmi-sim-dev"


def needs_shared(path: Path) -> pytest.MarkDecorator:
    return pytest.mark.skipif(not path.exists(), reason=f"{path} is not available")


@pytest.fixture(scope="session")
def kb() -> KnowledgeBase:
    return KnowledgeBase.from_path(KMI_ONTOLOGY)


@pytest.fixture(scope="session")
def kmi_catalogue() -> dict[str, dict[str, object]]:
    raw = json.loads((KMI / "KMi_obj_catalogue.json").read_text())
    return {k.replace(" ", "_"): v for k, v in raw.items()}


def render_box(
    width: float,
    height: float,
    depth: float,
    distance: float,
    yaw_deg: float = 0.0,
    intr: Intrinsics = KMI_ASTRA,
    center_px: tuple[float, float] | None = None,
    background: float | None = None,
    scale: float = 1000.0,
    wall_yaw_deg: float = 0.0,
    pad: int = 6,
) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """Ray-cast an upright box (metres) into a depth crop: ``(H, W) uint16`` and its xyxy.

    The box's front-face centre lies at ``distance`` on the ray through ``center_px`` (default
    the principal point); ``yaw_deg`` turns it about the vertical axis; ``background`` puts a
    wall at that depth behind the box's centre (turned by ``wall_yaw_deg``), cropped with
    ``pad`` pixels of it around the box, else pixels that miss the box read 0.
    """
    cu, cv = center_px if center_px is not None else (intr.cx, intr.cy)
    c = np.array(
        [(cu - intr.cx) / intr.fx * distance, (cv - intr.cy) / intr.fy * distance, distance]
    )
    c = c + np.array([0.0, 0.0, depth / 2])  # box centre behind its front face
    yaw = np.radians(yaw_deg)
    rot = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    half = np.array([width, height, depth]) / 2
    us, vs = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    rays = np.stack(
        [(us - intr.cx) / intr.fx, (vs - intr.cy) / intr.fy, np.ones_like(us, float)], -1
    )
    # slab intersection in the box frame
    o = rot.T @ (-c)
    d = rays @ rot  # (H, W, 3): rot.T @ ray
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - o) / d
        t2 = (half - o) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
    hit = (tmax >= tmin) & (tmin > 0)
    z = np.where(hit, tmin, 0.0)  # ray z component is 1, so t is depth
    if background is not None:
        wy = np.radians(wall_yaw_deg)
        n = np.array([np.sin(wy), 0.0, np.cos(wy)])
        p0 = np.array([c[0], c[1], background])
        wall = (p0 @ n) / (rays @ n)  # ray z component is 1
        z = np.where(hit & (z < wall), z, wall)
    rows, cols = np.nonzero(hit)
    x0, x1, y0, y1 = cols.min(), cols.max() + 1, rows.min(), rows.max() + 1
    if background is not None:
        x0, y0 = max(0, x0 - pad), max(0, y0 - pad)
        x1, y1 = min(intr.width, x1 + pad), min(intr.height, y1 + pad)
    crop = z[y0:y1, x0:x1]
    return np.round(crop * scale).astype(np.uint16), (int(x0), int(y0), int(x1), int(y1))


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LiveServer:
    """A real uvicorn server on a free loopback port, in a thread."""

    def __init__(self, app: object) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        config = uvicorn.Config(app, host="127.0.0.1", port=self.port, log_level="warning")  # type: ignore[arg-type]
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def __enter__(self) -> LiveServer:
        self.thread.start()
        deadline = time.time() + 20
        while not self.server.started:
            if time.time() > deadline or not self.thread.is_alive():
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.02)
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(10)


@pytest.fixture(scope="session")
def live_server() -> Iterator[LiveServer]:
    from app.main import create_app
    from app.settings import Settings

    settings = Settings(watch_ontology=False, max_pixels=640 * 480, max_upload_bytes=2_000_000)
    with LiveServer(create_app(settings)) as server:
        yield server
