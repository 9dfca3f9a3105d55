"""The SPARQL 1.1 Protocol endpoint, spoken to by real clients (SPARQLWrapper, httpx)."""

from __future__ import annotations

import csv
import io
import json
import socket
import threading
from collections.abc import Iterator

import httpx
import pytest
from SPARQLWrapper import CSV, JSON, POST, TURTLE, XML, SPARQLWrapper

from app.main import create_app
from app.settings import Settings
from tests.conftest import LiveServer

PLAUSIBLE = """
PREFIX fm: <https://w3id.org/fit-to-measure/size#>
PREFIX skos: <http://www.w3.org/2004/02/skos/core#>
PREFIX owl: <http://www.w3.org/2002/07/owl#>
PREFIX rdf: <http://www.w3.org/1999/02/22-rdf-syntax-ns#>
PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>
SELECT ?label WHERE {
  ?cls rdfs:subClassOf ?r ; skos:notation ?label .
  ?r owl:onProperty fm:hasFrontArea ; owl:allValuesFrom/owl:oneOf/rdf:rest*/rdf:first fm:AreaXS .
} ORDER BY ?label
"""


@pytest.fixture(scope="module")
def keyed() -> Iterator[LiveServer]:
    settings = Settings(
        watch_ontology=False, sparql_update="key", api_key="s3cret", sparql_max_results=500
    )
    with LiveServer(create_app(settings)) as server:
        yield server


def test_sparqlwrapper_select_in_every_result_format(live_server: LiveServer) -> None:
    sw = SPARQLWrapper(f"{live_server.url}/sparql")
    sw.setQuery(PLAUSIBLE)
    sw.setReturnFormat(JSON)
    labels = [b["label"]["value"] for b in sw.query().convert()["results"]["bindings"]]
    assert "mug" in labels and "mobile_phone" in labels and "door" not in labels
    sw.setReturnFormat(XML)
    xml = sw.query().convert()
    assert len(xml.getElementsByTagName("result")) == len(labels)
    sw.setMethod(POST)
    sw.setReturnFormat(CSV)
    rows = list(csv.reader(io.StringIO(sw.query().convert().decode())))
    assert rows[0] == ["label"] and [r[0] for r in rows[1:]] == labels


def test_construct_as_turtle_and_describe(live_server: LiveServer) -> None:
    sw = SPARQLWrapper(f"{live_server.url}/sparql")
    owl_class = "<http://www.w3.org/2002/07/owl#Class>"
    sw.setQuery(f"CONSTRUCT {{ ?c a {owl_class} }} WHERE {{ ?c a {owl_class} }}")
    sw.setReturnFormat(TURTLE)
    text = sw.query().convert().decode()
    assert "FireExtinguisher" in text
    for media in ("application/n-triples", "application/rdf+xml", "application/ld+json"):
        r = httpx.get(
            f"{live_server.url}/sparql",
            params={"query": "DESCRIBE <https://w3id.org/fit-to-measure/size#AreaXS>"},
            headers={"Accept": media},
        )
        assert r.status_code == 200 and r.headers["content-type"].startswith(media)
        assert "AreaXS" in r.text or "0.007" in r.text


def test_protocol_forms_and_negotiation(live_server: LiveServer) -> None:
    url = f"{live_server.url}/sparql"
    ask = "ASK { ?s ?p ?o }"
    direct = httpx.post(url, content=ask, headers={"Content-Type": "application/sparql-query"})
    assert direct.json() == {"head": {}, "boolean": True}
    form = httpx.post(
        url, data={"query": "SELECT (1 AS ?x) {}"}, headers={"Accept": "text/tab-separated-values"}
    )
    assert form.text.splitlines()[0] == "?x" and form.headers["content-type"].startswith(
        "text/tab-separated-values"
    )
    q = httpx.get(
        url,
        params={"query": "SELECT (1 AS ?x) {}"},
        headers={"Accept": "text/csv;q=0.5, application/sparql-results+xml;q=0.9"},
    )
    assert q.headers["content-type"].startswith("application/sparql-results+xml")
    assert httpx.get(url, params={"query": ask}, headers={"Accept": "image/png"}).status_code == 406
    graph = httpx.get(
        url, params={"query": "SELECT * {}", "default-graph-uri": "http://example.org/none"}
    )
    assert graph.status_code == 200 and json.loads(graph.text)["results"]["bindings"] == [{}]


def test_service_description(live_server: LiveServer) -> None:
    r = httpx.get(f"{live_server.url}/sparql", headers={"Accept": "text/turtle"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/turtle")
    assert "sparql-service-description#Service" in r.text and "SPARQL11Query" in r.text
    assert "SPARQL11Update" not in r.text  # updates are off by default


def test_errors_are_4xx_problems(live_server: LiveServer) -> None:
    url = f"{live_server.url}/sparql"
    r = httpx.get(url, params={"query": "SELEKT * WHERE {}"})
    assert r.status_code == 400 and r.headers["content-type"].startswith("application/problem+json")
    assert httpx.put(url, content=b"x").status_code == 405
    assert httpx.post(url, content=b"x", headers={"Content-Type": "text/plain"}).status_code == 415
    assert httpx.post(url, data={"query": "ASK {}", "update": "CLEAR ALL"}).status_code == 400
    r = httpx.post(url, data={"update": "CLEAR ALL"})
    assert r.status_code == 403 and "off" in r.json()["detail"]


def _listener() -> tuple[socket.socket, list[bytes]]:
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(5)
    srv.settimeout(0.2)
    seen: list[bytes] = []

    def accept() -> None:
        for _ in range(15):
            try:
                conn, _ = srv.accept()
            except (TimeoutError, OSError):
                continue
            seen.append(conn.recv(1024))
            conn.close()

    threading.Thread(target=accept, daemon=True).start()
    return srv, seen


@pytest.mark.parametrize(
    "text",
    [
        "SELECT * WHERE { SERVICE <http://127.0.0.1:{port}/sparql> { ?s ?p ?o } }",
        "select * where { service silent <http://127.0.0.1:{port}/x> { ?s ?p ?o } }",
        "SELECT * WHERE { SERV\\u0049CE <http://127.0.0.1:{port}/x> { ?s ?p ?o } }",
    ],
)
def test_service_is_refused_without_any_outbound_request(
    live_server: LiveServer, text: str
) -> None:
    srv, seen = _listener()
    port = srv.getsockname()[1]
    r = httpx.post(f"{live_server.url}/sparql", data={"query": text.replace("{port}", str(port))})
    assert r.status_code == 403 and "SERVICE" in r.json()["detail"]
    import time

    time.sleep(0.5)
    srv.close()
    assert seen == []


def test_keywords_inside_strings_and_iris_are_fine(live_server: LiveServer) -> None:
    q = 'SELECT ?x WHERE { BIND("SERVICE and LOAD" AS ?x) } # SERVICE in a comment'
    r = httpx.get(f"{live_server.url}/sparql", params={"query": q})
    assert r.status_code == 200, r.text


def test_updates_need_the_key_and_change_only_the_served_store(keyed: LiveServer) -> None:
    from ontology import KMI_ONTOLOGY

    before = KMI_ONTOLOGY.read_bytes()
    url = f"{keyed.url}/sparql"
    upd = """PREFIX fm: <https://w3id.org/fit-to-measure/size#>
    INSERT DATA { <urn:x:probe> fm:ordinal 42 }"""
    assert httpx.post(url, data={"update": upd}).status_code == 401
    bad = httpx.post(url, data={"update": upd}, headers={"Authorization": "Bearer nope"})
    assert bad.status_code == 401 and bad.headers.get("www-authenticate") == "Bearer"
    ok = httpx.post(
        url,
        content=upd,
        headers={"Content-Type": "application/sparql-update", "Authorization": "Bearer s3cret"},
    )
    assert ok.status_code == 204
    r = httpx.get(url, params={"query": "ASK { <urn:x:probe> ?p 42 }"})
    assert r.json()["boolean"] is True
    load = httpx.post(
        url,
        data={"update": "LOAD <http://127.0.0.1:1/x>"},
        headers={"Authorization": "Bearer s3cret"},
    )
    assert load.status_code == 403 and "LOAD" in load.json()["detail"]
    assert KMI_ONTOLOGY.read_bytes() == before
    sd = httpx.get(url, headers={"Accept": "text/turtle"}).text
    assert "SPARQL11Update" in sd


def test_open_updates_refuse_a_public_bind() -> None:
    import asyncio

    app = create_app(Settings(watch_ontology=False, sparql_update="open", bind_host="0.0.0.0"))

    async def start() -> None:
        async with app.router.lifespan_context(app):
            pass

    with pytest.raises(RuntimeError, match="loopback"):
        asyncio.run(start())


def test_protocol_dataset_and_base_for_updates(keyed: LiveServer) -> None:
    url = f"{keyed.url}/sparql"
    auth = {"Authorization": "Bearer s3cret", "Content-Type": "application/sparql-update"}
    load = "INSERT DATA { GRAPH <urn:g:1> { <urn:x:a> <urn:x:p> 7 } }"
    assert httpx.post(url, content=load, headers=auth).status_code == 204
    copy = "INSERT { <urn:x:copy> <urn:x:p> ?o } WHERE { ?s <urn:x:p> ?o }"
    r = httpx.post(url, params={"using-graph-uri": "urn:g:1"}, content=copy, headers=auth)
    assert r.status_code == 204, r.text
    ask = httpx.get(url, params={"query": "ASK { <urn:x:copy> <urn:x:p> 7 }"}).json()
    assert ask["boolean"] is True
    conflict = "WITH <urn:g:1> INSERT { <urn:x:b> <urn:x:p> 1 } WHERE {}"
    r = httpx.post(url, params={"using-graph-uri": "urn:g:1"}, content=conflict, headers=auth)
    assert r.status_code == 400 and "WITH" in r.json()["detail"]
    relative = "INSERT DATA { <rel> <urn:x:p> 1 }"
    assert httpx.post(url, content=relative, headers=auth).status_code == 204
    resolved = f"{keyed.url}/rel"  # relative IRIs resolve against the endpoint's URL
    q = httpx.get(url, params={"query": f"ASK {{ <{resolved}> ?p ?o }}"})
    assert q.json()["boolean"] is True


def test_with_using_rewrites_only_modify_operations() -> None:
    from reasoner.sparql_results import with_using

    text = 'DELETE WHERE { ?s ?p "WHERE" } ; INSERT { ?s ?p 1 } WHERE { ?s ?p 2 }'
    out = with_using(text, ["urn:g"], ["urn:n"])
    assert out.count("USING <urn:g>") == 1 and "USING NAMED <urn:n> WHERE { ?s ?p 2 }" in out
    assert out.startswith('DELETE WHERE { ?s ?p "WHERE" }')


def test_result_cap(keyed: LiveServer) -> None:
    r = httpx.get(f"{keyed.url}/sparql", params={"query": "SELECT * { ?s ?p ?o }"})
    assert r.status_code == 503 and "more than 500 rows" in r.json()["detail"]
    small = httpx.get(f"{keyed.url}/sparql", params={"query": "SELECT * { ?s ?p ?o } LIMIT 10"})
    assert small.status_code == 200 and len(small.json()["results"]["bindings"]) == 10


def test_cors_is_configurable() -> None:
    settings = Settings(
        watch_ontology=False, compute_processes=0, cors_origins=["http://robot.local"]
    )
    with LiveServer(create_app(settings)) as server:
        pre = httpx.options(
            f"{server.url}/sparql",
            headers={"Origin": "http://robot.local", "Access-Control-Request-Method": "POST"},
        )
        assert pre.headers.get("access-control-allow-origin") == "http://robot.local"
        other = httpx.get(f"{server.url}/healthz", headers={"Origin": "http://elsewhere"})
        assert "access-control-allow-origin" not in other.headers
