"""Bounded load test on loopback: the detection endpoint against a trivial one, same client.

Starts ``fitmeasure serve`` and a trivial FastAPI app that only reads the same multipart
payload (each a single uvicorn process), sends --requests POSTs of one median-sized crop of
kmi-sim-dev at --concurrency from one asyncio client, and prints requests/s, p50/p99
latency and errors for both, then the ratio. Loopback only; it stops by itself.

    .venv/bin/python benchmarks/http_load.py [--requests 2000] [--concurrency 8]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT.parent / "shared/bench/kmi-sim-dev"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def median_detection(bench: Path) -> tuple[bytes, dict[str, object]]:
    rows = [json.loads(line) for line in (bench / "detections.jsonl").read_text().splitlines()]
    rows.sort(
        key=lambda r: (
            (r["crop_xyxy"][2] - r["crop_xyxy"][0]) * (r["crop_xyxy"][3] - r["crop_xyxy"][1])
        )
    )
    r = rows[len(rows) // 2]
    spec = {
        k: r[k]
        for k in ("ranking", "score_kind", "intrinsics", "depth_scale", "crop_xyxy", "region")
    }
    x0, y0, x1, y1 = r["crop_xyxy"]
    n = len(r["ranking"])
    print(f"median crop: detection {r['id']}, {x1 - x0}x{y1 - y0} px, {n} ranking entries")
    return (bench / r["depth"]).read_bytes(), spec


def start(cmd: list[str], port: int, env: dict[str, str]) -> subprocess.Popen[bytes]:
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT
    )
    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            httpx.get(f"http://127.0.0.1:{port}/docs", timeout=1)
            return proc
        except httpx.HTTPError:
            if proc.poll() is not None:
                raise RuntimeError(f"{cmd[0]} exited") from None
            time.sleep(0.2)
    proc.kill()
    raise RuntimeError("server did not start")


async def load(
    url: str, depth: bytes, spec: dict[str, object], n: int, conc: int
) -> dict[str, float]:
    latencies: list[float] = []
    errors = 0
    payload = json.dumps(spec)
    queue: asyncio.Queue[int] = asyncio.Queue()
    for i in range(n):
        queue.put_nowait(i)
    limits = httpx.Limits(max_connections=conc, max_keepalive_connections=conc)
    async with httpx.AsyncClient(timeout=30, limits=limits) as client:

        async def worker() -> None:
            nonlocal errors
            while True:
                try:
                    queue.get_nowait()
                except asyncio.QueueEmpty:
                    return
                t0 = time.perf_counter()
                try:
                    r = await client.post(
                        url,
                        files={"depth": ("d.png", depth, "image/png")},
                        data={"detection": payload},
                    )
                    if r.status_code != 200:
                        errors += 1
                except httpx.HTTPError:
                    errors += 1
                latencies.append(time.perf_counter() - t0)

        for _ in range(20):  # warm-up
            await client.post(
                url, files={"depth": ("d.png", depth, "image/png")}, data={"detection": payload}
            )
        t0 = time.perf_counter()
        await asyncio.gather(*(worker() for _ in range(conc)))
        wall = time.perf_counter() - t0
    latencies.sort()
    return {
        "rps": n / wall,
        "p50_ms": statistics.median(latencies) * 1e3,
        "p99_ms": latencies[int(0.99 * (len(latencies) - 1))] * 1e3,
        "errors": errors,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=2000)
    parser.add_argument("--concurrency", type=int, default=8)
    parser.add_argument("--bench", type=Path, default=BENCH)
    args = parser.parse_args()
    depth, spec = median_detection(args.bench)
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "FITMEASURE_WATCH_ONTOLOGY": "false",
    }
    bin_dir = Path(sys.executable).parent
    results = {}
    for name, cmd in (
        (
            "trivial",
            [
                str(bin_dir / "uvicorn"),
                "--app-dir",
                str(ROOT / "benchmarks"),
                "trivial_app:app",
                "--log-level",
                "warning",
            ],
        ),
        ("detection", [str(bin_dir / "fitmeasure"), "serve", "--log-level", "warning"]),
    ):
        port = free_port()
        proc = start([*cmd, "--host", "127.0.0.1", "--port", str(port)], port, env)
        try:
            res = asyncio.run(
                load(
                    f"http://127.0.0.1:{port}/v1/detections",
                    depth,
                    spec,
                    args.requests,
                    args.concurrency,
                )
            )
        finally:
            proc.terminate()
            proc.wait(10)
        results[name] = res
        print(
            f"{name:<10} {args.requests} requests at concurrency {args.concurrency}: "
            f"{res['rps']:.0f} requests/s, p50 {res['p50_ms']:.1f} ms, p99 {res['p99_ms']:.1f} ms, "
            f"{res['errors']:.0f} errors"
        )
    ratio = results["detection"]["rps"] / results["trivial"]["rps"]
    print(f"detection endpoint throughput = {ratio:.0%} of the trivial endpoint's (target >= 25%)")


if __name__ == "__main__":
    main()
