"""The SPARQL 1.1 Protocol endpoint (``/sparql``) and the ontology resource (``/ontology``)."""

from __future__ import annotations

import hmac
import ipaddress
from typing import Annotated, Any
from urllib.parse import parse_qs

import anyio
import httpx
import pyoxigraph as ox
from fastapi import APIRouter, Depends, Request, Response

from app.negotiate import choose
from app.problems import ServiceProblem
from app.settings import Settings, get_settings
from app.state import KBHolder
from reasoner.kb import KnowledgeBase
from reasoner.owlcheck import validate_replacement
from reasoner.sparql_results import (
    GRAPH_MEDIA,
    Limits,
    QueryTooExpensive,
    check_allowed,
    run_query,
    run_update,
    serialise,
)

router = APIRouter(tags=["sparql"])
SettingsDep = Annotated[Settings, Depends(get_settings)]

SD = "http://www.w3.org/ns/sparql-service-description#"
_RESULT_OFFER = [
    "application/sparql-results+json",
    "application/sparql-results+xml",
    "text/csv",
    "text/tab-separated-values",
    "application/json",
    "application/xml",
]
_GRAPH_OFFER = [
    "text/turtle",
    "application/n-triples",
    "application/rdf+xml",
    "application/ld+json",
    "text/plain",
]
_UPLOAD_FORMATS = {
    "text/turtle": ox.RdfFormat.TURTLE,
    "application/x-turtle": ox.RdfFormat.TURTLE,
    "application/n-triples": ox.RdfFormat.N_TRIPLES,
    "application/rdf+xml": ox.RdfFormat.RDF_XML,
    "application/ld+json": ox.RdfFormat.JSON_LD,
}


def is_loopback(host: str) -> bool:
    if host in ("localhost", ""):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _holder(request: Request) -> KBHolder:
    holder: KBHolder = request.app.state.kb
    return holder


def _media(request: Request) -> str:
    return request.headers.get("content-type", "").split(";")[0].strip().lower()


async def _params(request: Request) -> dict[str, list[str]]:
    """Protocol parameters from the query string and, for form posts, the body."""
    params = parse_qs(request.url.query, keep_blank_values=True)
    if request.method == "POST" and _media(request) == "application/x-www-form-urlencoded":
        body = (await request.body()).decode("utf-8", errors="replace")
        for k, v in parse_qs(body, keep_blank_values=True).items():
            params.setdefault(k, []).extend(v)
    return params


def _one(params: dict[str, list[str]], name: str) -> str | None:
    values = params.get(name)
    if not values:
        return None
    if len(values) > 1:
        raise ServiceProblem(400, "Bad request", f"more than one '{name}' parameter")
    return values[0]


def _authorise_update(request: Request, settings: Settings) -> None:
    mode = settings.sparql_update
    if mode == "off":
        raise ServiceProblem(
            403, "Updates disabled", "SPARQL updates are off (FITMEASURE_SPARQL_UPDATE=off)"
        )
    if mode == "key":
        _require_key(request, settings)


def _require_key(request: Request, settings: Settings) -> None:
    if not settings.api_key:
        raise ServiceProblem(403, "Forbidden", "no FITMEASURE_API_KEY is configured on the server")
    auth = request.headers.get("authorization", "")
    scheme, _, token = auth.partition(" ")
    if scheme.lower() != "bearer" or not hmac.compare_digest(token.strip(), settings.api_key):
        raise ServiceProblem(
            401,
            "Unauthorized",
            "send Authorization: Bearer <FITMEASURE_API_KEY>",
            headers={"WWW-Authenticate": "Bearer"},
        )


def _limits(settings: Settings) -> Limits:
    return Limits(timeout_s=settings.sparql_timeout_s, max_results=settings.sparql_max_results)


async def _run(request: Request, settings: Settings, fn: Any, *args: Any) -> Any:
    try:
        with anyio.fail_after(settings.sparql_timeout_s + 1.0):
            return await anyio.to_thread.run_sync(
                fn, *args, limiter=request.app.state.limiter, abandon_on_cancel=True
            )
    except QueryTooExpensive as exc:
        raise ServiceProblem(503, "Query too expensive", str(exc)) from None
    except TimeoutError:
        raise ServiceProblem(
            503, "Query too expensive", f"the query ran longer than {settings.sparql_timeout_s} s"
        ) from None


def service_description(request: Request, settings: Settings) -> ox.Store:
    store = ox.Store()
    me = ox.NamedNode(str(request.url.replace(query="")))
    sd = lambda name: ox.NamedNode(SD + name)  # noqa: E731
    rdf_type = ox.NamedNode("http://www.w3.org/1999/02/22-rdf-syntax-ns#type")
    node = ox.BlankNode()
    triples: list[tuple[ox.BlankNode, ox.NamedNode, ox.NamedNode | ox.BlankNode]] = [
        (node, rdf_type, sd("Service")),
        (node, sd("endpoint"), me),
        (node, sd("supportedLanguage"), sd("SPARQL11Query")),
    ]
    if settings.sparql_update != "off":
        triples.append((node, sd("supportedLanguage"), sd("SPARQL11Update")))
    for fmt in (
        "http://www.w3.org/ns/formats/SPARQL_Results_JSON",
        "http://www.w3.org/ns/formats/SPARQL_Results_XML",
        "http://www.w3.org/ns/formats/SPARQL_Results_CSV",
        "http://www.w3.org/ns/formats/SPARQL_Results_TSV",
        "http://www.w3.org/ns/formats/Turtle",
        "http://www.w3.org/ns/formats/N-Triples",
        "http://www.w3.org/ns/formats/RDF_XML",
        "http://www.w3.org/ns/formats/JSON-LD",
    ):
        triples.append((node, sd("resultFormat"), ox.NamedNode(fmt)))
    dataset, graph = ox.BlankNode(), ox.BlankNode()
    triples += [
        (node, sd("defaultDataset"), dataset),
        (dataset, rdf_type, sd("Dataset")),
        (dataset, sd("defaultGraph"), graph),
        (graph, rdf_type, sd("Graph")),
    ]
    for s, p, o in triples:
        store.add(ox.Quad(s, p, o))
    return store


def _graph_response(request: Request, store: ox.Store) -> Response:
    media = choose(request.headers.get("accept"), _GRAPH_OFFER)
    if media is None:
        raise ServiceProblem(406, "Not acceptable", f"offered: {', '.join(_GRAPH_OFFER)}")
    body = store.dump(format=GRAPH_MEDIA[media], from_graph=ox.DefaultGraph()) or b""
    return Response(body, media_type=media)


async def _query(
    request: Request, settings: Settings, text: str, params: dict[str, list[str]]
) -> Response:
    check_allowed(text)
    holder = _holder(request)
    remote = request.app.state.remote
    if remote is not None:
        return await _forward_query(request, remote.query_url, text, params)
    kind, payload = await _run(
        request,
        settings,
        run_query,
        holder.kb.store,
        text,
        _limits(settings),
        params.get("default-graph-uri"),
        params.get("named-graph-uri"),
        _base(request),
    )
    offer = _GRAPH_OFFER if kind == "graph" else _RESULT_OFFER
    media = choose(request.headers.get("accept"), offer)
    if media is None:
        raise ServiceProblem(
            406, "Not acceptable", f"this query can be answered as {', '.join(offer)}"
        )
    body = serialise(kind, payload, media)
    ctype = (
        media
        if media not in ("text/csv", "text/tab-separated-values")
        else f"{media}; charset=utf-8"
    )
    return Response(body, media_type=ctype)


async def _forward_query(
    request: Request, url: str, text: str, params: dict[str, list[str]]
) -> Response:
    form: dict[str, Any] = {"query": text}
    for name in ("default-graph-uri", "named-graph-uri"):
        if params.get(name):
            form[name] = params[name]
    headers = {"Accept": request.headers.get("accept", "*/*")}
    async with httpx.AsyncClient(timeout=request.app.state.settings.sparql_timeout_s) as client:
        try:
            r = await client.post(url, data=form, headers=headers)
        except httpx.HTTPError as exc:
            raise ServiceProblem(
                502, "Store unavailable", f"the SPARQL store did not answer: {exc}"
            ) from None
    if r.status_code >= 500:
        raise ServiceProblem(502, "Store error", f"the SPARQL store answered {r.status_code}")
    if r.status_code >= 400:
        raise ServiceProblem(r.status_code, "Store refused the query", r.text[:2000])
    return Response(r.content, media_type=r.headers.get("content-type"))


def _base(request: Request) -> str:
    """The service's base IRI for relative IRIs in requests: the endpoint itself."""
    return str(request.url.replace(query=""))


async def _update(
    request: Request, settings: Settings, text: str, params: dict[str, list[str]]
) -> Response:
    _authorise_update(request, settings)
    check_allowed(text)
    holder = _holder(request)
    remote = request.app.state.remote
    if remote is not None:
        try:
            await anyio.to_thread.run_sync(remote.update, text)
        except httpx.HTTPStatusError as exc:
            raise ServiceProblem(
                exc.response.status_code if exc.response.status_code < 500 else 502,
                "Store refused the update",
                exc.response.text[:2000],
            ) from None
        await anyio.to_thread.run_sync(request.app.state.refresh_remote)
        return Response(status_code=204)
    await _run(
        request,
        settings,
        run_update,
        holder.kb.store,
        text,
        _base(request),
        params.get("using-graph-uri"),
        params.get("using-named-graph-uri"),
    )
    await anyio.to_thread.run_sync(holder.refresh_from_store)
    return Response(status_code=204)


_DOC = {
    "parameters": [
        {"name": "query", "in": "query", "required": False, "schema": {"type": "string"}},
        {
            "name": "default-graph-uri",
            "in": "query",
            "required": False,
            "schema": {"type": "string"},
        },
        {"name": "named-graph-uri", "in": "query", "required": False, "schema": {"type": "string"}},
    ]
}


@router.get(
    "/sparql",
    summary="SPARQL 1.1 query by GET; without a query, the service description",
    openapi_extra=_DOC,
    response_class=Response,
)
async def sparql_get(request: Request, settings: SettingsDep) -> Response:
    params = await _params(request)
    if "update" in params:
        raise ServiceProblem(405, "Method not allowed", "updates must be POSTed")
    text = _one(params, "query")
    if text is None:
        return _graph_response(request, service_description(request, settings))
    return await _query(request, settings, text, params)


@router.post(
    "/sparql",
    summary="SPARQL 1.1 query or update by POST (form, sparql-query or sparql-update body)",
    openapi_extra={
        **_DOC,
        "requestBody": {
            "content": {
                "application/x-www-form-urlencoded": {
                    "schema": {
                        "type": "object",
                        "properties": {"query": {"type": "string"}, "update": {"type": "string"}},
                    }
                },
                "application/sparql-query": {"schema": {"type": "string"}},
                "application/sparql-update": {"schema": {"type": "string"}},
            }
        },
    },
    response_class=Response,
)
async def sparql_post(request: Request, settings: SettingsDep) -> Response:
    media = _media(request)
    params = await _params(request)
    if media == "application/x-www-form-urlencoded":
        query, update = _one(params, "query"), _one(params, "update")
        if (query is None) == (update is None):
            raise ServiceProblem(400, "Bad request", "send exactly one of 'query' and 'update'")
        if query is not None:
            return await _query(request, settings, query, params)
        return await _update(request, settings, update or "", params)
    if media in ("application/sparql-query", "application/sparql-update"):
        if "query" in params or "update" in params:
            raise ServiceProblem(400, "Bad request", "the operation is in the body, not the URL")
        text = (await request.body()).decode("utf-8", errors="replace")
        if media == "application/sparql-query":
            return await _query(request, settings, text, params)
        return await _update(request, settings, text, params)
    raise ServiceProblem(
        415,
        "Unsupported media type",
        "POST application/x-www-form-urlencoded, application/sparql-query or "
        f"application/sparql-update, not {media or 'no content type'}",
    )


@router.get(
    "/ontology",
    summary="The served ontology (Turtle, RDF/XML, N-Triples, JSON-LD)",
    response_class=Response,
)
def get_ontology(request: Request) -> Response:
    kb: KnowledgeBase = _holder(request).kb
    return _graph_response(request, kb.store)


@router.put(
    "/ontology",
    summary="Replace the served ontology after validation (API key)",
    openapi_extra={
        "requestBody": {"content": {m: {"schema": {"type": "string"}} for m in _UPLOAD_FORMATS}}
    },
)
async def put_ontology(request: Request, settings: SettingsDep) -> dict[str, Any]:
    _require_key(request, settings)
    fmt = _UPLOAD_FORMATS.get(_media(request))
    if fmt is None:
        raise ServiceProblem(
            415, "Unsupported media type", f"send one of {', '.join(_UPLOAD_FORMATS)}"
        )
    data = await request.body()
    holder = _holder(request)
    new = await anyio.to_thread.run_sync(validate_replacement, data, fmt, holder.kb)
    holder.replace(new)
    return {"status": "replaced", "classes": len(new.classes), "triples": len(new.store)}
