"""W3C SPARQL 1.1 conformance of the /sparql endpoint, beside the Oxigraph server, in one run.

Starts a scratch Fit to Measure service (FITMEASURE_SPARQL_UPDATE=open, loopback only) and an
in-memory ``oxigraph serve``, and runs the npm package rdf-test-suite (installed into
benchmarks/conformance/node_modules on first use) over the local copy of the test suites in
``shared/w3c/sparql11``: query evaluation, protocol and service description. The engine
(benchmarks/conformance/engine.js) wipes each store before every test.

    .venv/bin/python benchmarks/conformance.py [--suites query,protocol,service-description]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
HERE = ROOT / "benchmarks" / "conformance"
W3C = ROOT.parent / "shared" / "w3c" / "sparql11"
BASE_URL = "http://www.w3.org/2009/sparql/docs/tests/data-sparql11/"
SUITES = {
    "query": "manifest-sparql11-query.ttl",
    "protocol": "protocol/manifest.ttl",
    "service-description": "service-description/manifest.ttl",
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait(url: str, proc: subprocess.Popen[bytes]) -> None:
    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            httpx.get(url, timeout=1)
            return
        except httpx.HTTPError:
            if proc.poll() is not None:
                raise RuntimeError(f"{proc.args} exited") from None
            time.sleep(0.2)
    raise RuntimeError(f"{url} did not answer")


def ensure_node_modules() -> Path:
    runner = HERE / "node_modules" / "rdf-test-suite" / "bin" / "Runner.js"
    if not runner.exists():
        if shutil.which("npm") is None:
            raise SystemExit("npm is needed (Debian: apt-get install npm)")
        subprocess.run(
            ["npm", "install", "--no-audit", "--no-fund", "--prefix", str(HERE)], check=True
        )
    return runner


def run_suite(runner: Path, manifest: str, query_url: str, update_url: str) -> tuple[int, int, str]:
    env = {**os.environ, "QUERY_URL": query_url, "UPDATE_URL": update_url}
    cmd = [
        "node",
        str(runner),
        str((HERE / "engine.js").relative_to(ROOT)),
        BASE_URL + manifest,
        "-m",
        f"{BASE_URL}~{W3C}/",
        "-e",
        "-o",
        "summary",
        "-d",
        "10000",
        "-i",
        json.dumps({"protocolEndpoint": query_url, "serviceDescriptionEndpoint": query_url}),
    ]
    out = subprocess.run(
        cmd, env=env, capture_output=True, text=True, timeout=1800, check=False, cwd=ROOT
    )
    text = out.stdout + out.stderr
    m = re.search(r"(\d+) / (\d+) tests succeeded", text)
    if not m:
        raise SystemExit(f"rdf-test-suite did not report a summary:\n{text[-3000:]}")
    return int(m.group(1)), int(m.group(2)), text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suites", default="query,protocol,service-description")
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args()
    runner = ensure_node_modules()
    bin_dir = Path(sys.executable).parent
    ours_port, oxi_port = free_port(), free_port()
    env = {
        **os.environ,
        "FITMEASURE_SPARQL_UPDATE": "open",
        "FITMEASURE_WATCH_ONTOLOGY": "false",
        "FITMEASURE_SPARQL_MAX_RESULTS": "1000000",
    }
    ours = subprocess.Popen(
        [
            str(bin_dir / "fitmeasure"),
            "serve",
            "--host",
            "127.0.0.1",
            "--port",
            str(ours_port),
            "--log-level",
            "warning",
        ],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    oxi = subprocess.Popen(
        [str(bin_dir / "oxigraph"), "serve", "--bind", f"127.0.0.1:{oxi_port}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait(f"http://127.0.0.1:{ours_port}/healthz", ours)
        wait(f"http://127.0.0.1:{oxi_port}/query?query=ASK%7B%7D", oxi)
        targets = {
            "fitmeasure /sparql": (f"http://127.0.0.1:{ours_port}/sparql",) * 2,
            "oxigraph serve": (
                f"http://127.0.0.1:{oxi_port}/query",
                f"http://127.0.0.1:{oxi_port}/update",
            ),
        }
        for suite in args.suites.split(","):
            for name, (q, u) in targets.items():
                ok, total, text = run_suite(runner, SUITES[suite], q, u)
                print(f"{suite:<20} {name:<20} {ok}/{total} passed")
                if args.verbose:
                    print("\n".join(ln for ln in text.splitlines() if "✖" in ln))
    finally:
        for p in (ours, oxi):
            p.terminate()
            p.wait(10)


if __name__ == "__main__":
    main()
