"""Replicas sharing one knowledge base on a real ``oxigraph serve`` process on loopback."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from app.main import create_app
from app.settings import Settings
from tests.conftest import LiveServer, free_port

OXIGRAPH = shutil.which("oxigraph") or str(Path(sys.executable).parent / "oxigraph")

TEAPOT = """
PREFIX fm: <https://w3id.org/fit-to-measure/size#>
PREFIX owl: <http://www.w3.org/2002/07/owl#>
PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>
PREFIX skos: <http://www.w3.org/2004/02/skos/core#>
INSERT DATA {
  <https://w3id.org/fit-to-measure/kmi#Teapot> a owl:Class ;
    rdfs:subClassOf fm:PhysicalObject ;
    skos:notation "teapot" ;
    rdfs:subClassOf [ a owl:Restriction ; owl:onProperty fm:hasFrontArea ;
      owl:allValuesFrom [ a owl:Class ; owl:oneOf ( fm:AreaSmall ) ] ] .
}
"""


@pytest.fixture()
def oxigraph(tmp_path: Path) -> Iterator[str]:
    if not Path(OXIGRAPH).exists():
        pytest.fail("the oxigraph server is not installed (pip install oxigraph)")
    port = free_port()
    proc = subprocess.Popen(
        [OXIGRAPH, "serve", "--location", str(tmp_path / "store"), "--bind", f"127.0.0.1:{port}"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.time() + 20
        while True:
            try:
                httpx.get(f"{url}/query", params={"query": "ASK {}"}, timeout=1)
                break
            except httpx.HTTPError:
                if time.time() > deadline or proc.poll() is not None:
                    raise RuntimeError("oxigraph serve did not start") from None
                time.sleep(0.1)
        yield url
    finally:
        proc.terminate()
        proc.wait(10)


def _replica(store: str) -> LiveServer:
    settings = Settings(
        store_query_url=f"{store}/query",
        store_update_url=f"{store}/update",
        store_refresh_s=0.3,
        sparql_update="key",
        api_key="k",
    )
    return LiveServer(create_app(settings))


def test_replicas_share_one_store(oxigraph: str) -> None:
    empty = httpx.get(
        f"{oxigraph}/query",
        params={"query": "ASK { ?s ?p ?o }"},
        headers={"Accept": "application/sparql-results+json"},
    )
    assert empty.json()["boolean"] is False
    with _replica(oxigraph) as a, _replica(oxigraph) as b:
        # the first replica found the store empty and loaded the bundled ontology into it
        count = httpx.get(
            f"{oxigraph}/query",
            params={"query": "SELECT (COUNT(*) AS ?n) { ?s ?p ?o }"},
            headers={"Accept": "application/sparql-results+json"},
        ).json()["results"]["bindings"][0]["n"]["value"]
        assert int(count) > 2000
        for r in (a, b):
            assert httpx.get(f"{r.url}/healthz").json()["classes"] == 60
        # an update through replica A reaches the store, and replica B follows
        resp = httpx.post(
            f"{a.url}/sparql", data={"update": TEAPOT}, headers={"Authorization": "Bearer k"}
        )
        assert resp.status_code == 204, resp.text

        def small(r: LiveServer) -> list[str]:
            params = {"area": "small"}
            return httpx.get(f"{r.url}/v1/plausible", params=params).json()["classes"]  # type: ignore[no-any-return]

        assert "teapot" in small(a)
        deadline = time.time() + 10
        while "teapot" not in small(b) and time.time() < deadline:
            time.sleep(0.1)
        assert "teapot" in small(b)
        q = httpx.get(
            f"{b.url}/sparql",
            params={"query": 'ASK { ?c <http://www.w3.org/2004/02/skos/core#notation> "teapot" }'},
            headers={"Accept": "application/sparql-results+json"},
        )
        assert q.json()["boolean"] is True
        refused = httpx.post(
            f"{b.url}/sparql",
            data={"query": "SELECT * { SERVICE <http://127.0.0.1:1/> { ?s ?p ?o } }"},
        )
        assert refused.status_code == 403
