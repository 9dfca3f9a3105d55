"""Where CPU-bound detection work runs: worker processes, off the event loop.

Threads would keep the event loop free too, but decoding, validation and the numpy calls
around the compiled size kernels release and re-take the GIL many times per detection; with
the event loop thread wanting it as well, each hand-over is an OS context switch. Worker
processes hold their own copy of the knowledge base (sent as N-Triples when the pool starts)
and the pool is rebuilt when the served knowledge base changes.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import Executor, ProcessPoolExecutor
from typing import Any

import pyoxigraph as ox

from app.detect import Answer
from perception.size import warm_up
from reasoner.kb import KnowledgeBase

log = logging.getLogger("fitmeasure")

_KB: KnowledgeBase | None = None


def _init(ntriples: bytes, source: str) -> None:
    global _KB
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _KB = KnowledgeBase.from_bytes(ntriples, ox.RdfFormat.N_TRIPLES, source=source)
    warm_up()  # load the compiled size kernels before the first request


def _call(fn: Callable[..., Answer], args: tuple[Any, ...]) -> Answer:
    assert _KB is not None, "worker not initialised"
    return fn(_KB, *args)


class ComputePool:
    """A process pool that follows the served knowledge base's generation."""

    def __init__(self, processes: int) -> None:
        self.processes = processes
        self._pool: Executor | None = None
        self._generation = -1
        self._ctx = multiprocessing.get_context("spawn")

    def _ensure(self, kb: KnowledgeBase, generation: int) -> Executor:
        if self._pool is None or generation != self._generation:
            old = self._pool
            nt = kb.store.dump(format=ox.RdfFormat.N_TRIPLES, from_graph=ox.DefaultGraph()) or b""
            self._pool = ProcessPoolExecutor(
                self.processes, mp_context=self._ctx, initializer=_init, initargs=(nt, kb.source)
            )
            self._generation = generation
            if old is not None:
                old.shutdown(wait=False, cancel_futures=False)
            log.info(
                "compute pool: %d processes on knowledge base generation %d",
                self.processes,
                generation,
            )
        return self._pool

    async def run(
        self, kb: KnowledgeBase, generation: int, fn: Callable[..., Answer], *args: Any
    ) -> Answer:
        """``fn(kb, *args)`` in a worker, with the worker's copy of ``kb``."""
        pool = self._ensure(kb, generation)
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(pool, _call, fn, args)

    def warm(self, kb: KnowledgeBase, generation: int) -> None:
        """Start the workers now rather than on the first request."""
        pool = self._ensure(kb, generation)
        for f in [pool.submit(os.getpid) for _ in range(self.processes)]:
            f.result()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
