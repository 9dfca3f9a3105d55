"""The served knowledge base: swapped atomically on reload, never half-loaded."""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from reasoner.errors import FitMeasureError
from reasoner.kb import KnowledgeBase

log = logging.getLogger("fitmeasure")


@dataclass
class KBHolder:
    """Holds the current :class:`KnowledgeBase`; readers take ``holder.kb`` once per request.

    A reload builds a complete new knowledge base first and then replaces the reference in
    one assignment, so a request sees either the old or the new one, never a mixture.
    """

    kb: KnowledgeBase
    path: Path | None = None
    loaded_at: float = field(default_factory=time.time)
    last_error: str | None = None
    generation: int = 1
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def replace(self, kb: KnowledgeBase) -> None:
        with self._lock:
            self.kb = kb
            self.loaded_at = time.time()
            self.last_error = None
            self.generation += 1

    def refresh_from_store(self) -> None:
        """Rebuild the lookups after a SPARQL update changed the served store in place.

        If the store no longer describes a usable knowledge base (an update removed the
        vocabulary, say), the detection API keeps the last good lookups and says so.
        """
        try:
            kb = KnowledgeBase.from_store(self.kb.store, source=self.kb.source)
        except FitMeasureError as exc:
            self.last_error = f"after a SPARQL update the store is no longer a size KB: {exc}"
            log.warning("%s", self.last_error)
            return
        self.replace(kb)

    def reload_from_file(self) -> bool:
        """Reload from :attr:`path`; on failure keep serving and remember why."""
        if self.path is None:
            return False
        try:
            kb = KnowledgeBase.from_path(self.path)
        except FitMeasureError as exc:
            problems = getattr(exc, "problems", [])
            self.last_error = f"{exc}" + (f" ({'; '.join(problems)})" if problems else "")
            log.warning(
                "ontology reload failed, still serving the last good one: %s", self.last_error
            )
            return False
        self.replace(kb)
        log.info("ontology reloaded from %s (%d classes)", self.path, len(kb.classes))
        return True


async def watch_ontology(holder: KBHolder, interval_s: float = 0.5) -> None:
    """Reload when the ontology file changes (Protégé saves in place)."""
    if holder.path is None:
        return
    path = holder.path

    def stamp() -> tuple[float, int] | None:
        try:
            st = path.stat()
        except OSError:
            return None
        return (st.st_mtime, st.st_size)

    last = stamp()
    while True:
        await asyncio.sleep(interval_s)
        now = stamp()
        if now is None or now == last:
            continue
        # wait for the writer to finish: the stamp must hold still for one interval
        await asyncio.sleep(interval_s)
        if stamp() != now:
            continue
        last = now
        await asyncio.to_thread(holder.reload_from_file)
