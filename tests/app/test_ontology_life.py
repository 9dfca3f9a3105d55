"""The ontology's life: GET and validated PUT, hot reload from a Protégé-style save."""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from app.main import create_app
from app.settings import Settings
from ontology import KMI_ONTOLOGY
from reasoner.owlcheck import resave_with_owlapi
from tests.conftest import LiveServer

KEY = {"Authorization": "Bearer k3y"}
BIN_AREA = "owl:oneOf ( fm:AreaLarge fm:AreaMedium )"  # rubbish_bin's admissible areas


def _without_bin(text: str) -> str:
    start = text.index("kmi:RubbishBin a owl:Class")
    end = text.index(" .\n", text.index("fm:hasAspectRatio", start)) + 3
    return text[:start] + text[end:]


def _edited(text: str) -> str:
    start = text.index("kmi:RubbishBin a owl:Class")
    end = text.index(" .\n", text.index("fm:hasAspectRatio", start))
    block = text[start:end]
    assert BIN_AREA in block
    return (
        text[:start]
        + block.replace(BIN_AREA, "owl:oneOf ( fm:AreaSmall fm:AreaMedium fm:AreaLarge )")
        + text[end:]
    )


@pytest.fixture()
def watched(tmp_path: Path) -> Iterator[tuple[LiveServer, Path]]:
    path = tmp_path / "kmi-size.ttl"
    shutil.copy(KMI_ONTOLOGY, path)
    settings = Settings(ontology=path, watch_ontology=True, api_key="k3y")
    with LiveServer(create_app(settings)) as server:
        yield server, path


def _small(url: str) -> list[str]:
    return httpx.get(f"{url}/v1/plausible", params={"area": "small"}).json()["classes"]


def _wait_for(cond, timeout: float = 10.0) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.time() + timeout
    while time.time() < deadline:
        if cond():
            return True
        time.sleep(0.2)
    return False


def test_get_ontology_by_accept(live_server: LiveServer) -> None:
    for media, needle in (
        ("text/turtle", "FireExtinguisher"),
        ("application/rdf+xml", "rdf:RDF"),
        ("application/n-triples", "<https://w3id.org/fit-to-measure/kmi#Mug>"),
        ("application/ld+json", "@id"),
    ):
        r = httpx.get(f"{live_server.url}/ontology", headers={"Accept": media})
        assert r.status_code == 200 and r.headers["content-type"].startswith(media)
        assert needle in r.text


def test_protege_save_is_picked_up_and_a_broken_save_is_not(
    watched: tuple[LiveServer, Path], tmp_path: Path
) -> None:
    server, path = watched
    assert "rubbish_bin" not in _small(server.url)
    # the Protégé workflow: change rubbish_bin's admissible sizes, save through the OWL API
    draft = tmp_path / "draft.ttl"
    draft.write_text(_edited(path.read_text()))
    resave_with_owlapi(draft, tmp_path / "saved.ttl")
    shutil.copy(tmp_path / "saved.ttl", path)
    assert _wait_for(lambda: "rubbish_bin" in _small(server.url))
    assert httpx.get(f"{server.url}/healthz").json()["status"] == "ok"
    # a broken save keeps the last good ontology serving, with a warning
    path.write_text(path.read_text()[:5000])
    assert _wait_for(lambda: httpx.get(f"{server.url}/healthz").json()["status"] == "degraded")
    health = httpx.get(f"{server.url}/healthz").json()
    assert "serving the previous one" in health["warning"]
    assert "rubbish_bin" in _small(server.url)


def test_put_validates_and_replaces(watched: tuple[LiveServer, Path]) -> None:
    server, path = watched
    url = f"{server.url}/ontology"
    good = _edited(KMI_ONTOLOGY.read_text())
    ttl = {"Content-Type": "text/turtle"}
    assert httpx.put(url, content=good, headers=ttl).status_code == 401
    cases = {
        "does not parse": "@prefix : <x> . :a :b",
        "class rubbish_bin was dropped": _without_bin(good),
        "OWL 2 DL": good + "\nfm:hasFrontArea a owl:DatatypeProperty .\n",
        "inconsistent": good + "\nfm:AreaXS a fm:PhysicalObject .\n",
    }
    for needle, body in cases.items():
        r = httpx.put(url, content=body, headers={**ttl, **KEY}, timeout=120)
        assert r.status_code == 422, (needle, r.text)
        doc = r.json()
        assert r.headers["content-type"].startswith("application/problem+json")
        assert needle in (doc["detail"] + " ".join(doc.get("problems", []))), (needle, doc)
        assert "rubbish_bin" not in _small(server.url)  # the previous ontology keeps serving
    r = httpx.put(url, content=good, headers={**ttl, **KEY}, timeout=120)
    assert r.status_code == 200, r.text
    assert "rubbish_bin" in _small(server.url)
    assert path.read_text() == KMI_ONTOLOGY.read_text()  # the file on disk is untouched
