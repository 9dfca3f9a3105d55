"""Where the knowledge base lives: the embedded store, or a remote SPARQL 1.1 store.

Embedded: the ontology file is loaded into an in-process pyoxigraph store.
Remote (``FITMEASURE_STORE_QUERY_URL`` and ``FITMEASURE_STORE_UPDATE_URL``): several service
replicas share one store; if it is empty at start, the service loads its ontology into it.
Each replica keeps a local copy of the store's default graph for its per-detection lookups
and refreshes it when the store changes (checked every ``store_refresh_s``).
"""

from __future__ import annotations

import asyncio
import hashlib
import logging
from pathlib import Path

import httpx
import pyoxigraph as ox

from app.settings import Settings
from app.state import KBHolder
from reasoner.errors import FitMeasureError, OntologyError
from reasoner.kb import KnowledgeBase

log = logging.getLogger("fitmeasure")

_ALL_TRIPLES = "CONSTRUCT { ?s ?p ?o } WHERE { ?s ?p ?o }"
_ANY_TRIPLE = "ASK { ?s ?p ?o }"


class RemoteStore:
    """A SPARQL 1.1 Protocol endpoint pair (query and update)."""

    def __init__(self, query_url: str, update_url: str, timeout: float = 30.0) -> None:
        self.query_url, self.update_url = query_url, update_url
        self.http = httpx.Client(timeout=timeout)
        self.digest: str | None = None

    def ask_any(self) -> bool:
        r = self.http.post(
            self.query_url,
            data={"query": _ANY_TRIPLE},
            headers={"Accept": "application/sparql-results+json"},
        )
        r.raise_for_status()
        return bool(r.json()["boolean"])

    def dump(self) -> bytes:
        r = self.http.post(
            self.query_url,
            data={"query": _ALL_TRIPLES},
            headers={"Accept": "application/n-triples"},
        )
        r.raise_for_status()
        return r.content

    def update(self, text: str) -> None:
        r = self.http.post(
            self.update_url,
            content=text.encode(),
            headers={"Content-Type": "application/sparql-update"},
        )
        r.raise_for_status()

    def refresh(self, holder: KBHolder) -> bool:
        """Re-read the store; swap the knowledge base in when its content changed."""
        try:
            data = self.dump()
        except httpx.HTTPError as exc:
            holder.last_error = f"the SPARQL store did not answer: {exc}"
            log.warning("%s", holder.last_error)
            return False
        digest = fingerprint(data)
        if digest == self.digest:
            return False
        try:
            kb = kb_from_ntriples(data, source=self.query_url)
        except FitMeasureError as exc:
            holder.last_error = f"the store no longer holds a usable size KB: {exc}"
            log.warning("%s", holder.last_error)
            return False
        self.digest = digest
        holder.replace(kb)
        log.info("knowledge base refreshed from %s", self.query_url)
        return True

    def load_ontology(self, path: Path) -> None:
        store = ox.Store()
        store.load(path.read_bytes(), format=ox.RdfFormat.TURTLE)
        nt = store.dump(format=ox.RdfFormat.N_TRIPLES, from_graph=ox.DefaultGraph()) or b""
        self.update("INSERT DATA {\n" + nt.decode() + "\n}")


def kb_from_ntriples(data: bytes, source: str) -> KnowledgeBase:
    return KnowledgeBase.from_bytes(data, ox.RdfFormat.N_TRIPLES, source=source)


def fingerprint(data: bytes) -> str:
    """Order-independent digest of N-Triples (blank node labels ignored)."""
    lines = sorted(
        line for line in data.decode(errors="replace").splitlines() if line and "_:" not in line
    )
    bnodes = sum(1 for line in data.decode(errors="replace").splitlines() if "_:" in line)
    return hashlib.sha256(("\n".join(lines) + f"\n#{bnodes}").encode()).hexdigest()


def open_store(settings: Settings) -> tuple[KnowledgeBase, Path | None, RemoteStore | None]:
    """The knowledge base to serve, the file to watch (embedded only) and the remote store."""
    path = Path(settings.ontology)
    if settings.store_query_url:
        if not settings.store_update_url:
            raise OntologyError("FITMEASURE_STORE_QUERY_URL needs FITMEASURE_STORE_UPDATE_URL too")
        remote = RemoteStore(settings.store_query_url, settings.store_update_url)
        if not remote.ask_any():
            log.info("the remote store is empty: loading %s into it", path)
            remote.load_ontology(path)
        data = remote.dump()
        remote.digest = fingerprint(data)
        return kb_from_ntriples(data, source=settings.store_query_url), None, remote
    return KnowledgeBase.from_path(path), path, None


async def watch_remote(remote: RemoteStore, holder: KBHolder, interval_s: float) -> None:
    """Keep a replica's lookups in step with the shared store."""
    while True:
        await asyncio.sleep(interval_s)
        await asyncio.to_thread(remote.refresh, holder)
