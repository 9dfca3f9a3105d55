"""The FastAPI application: built once per process by :func:`create_app`."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import sys
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any

import anyio
from fastapi import FastAPI, Request, Response
from fastapi.middleware.cors import CORSMiddleware
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app import problems
from app.metrics import Metrics
from app.settings import Settings, get_settings
from app.state import KBHolder, watch_ontology

log = logging.getLogger("fitmeasure")


class BodyLimit:
    """Refuse request bodies over ``limit`` bytes with 413, counting what actually arrives."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", []):
            if name == b"content-length" and value.isdigit() and int(value) > self.limit:
                await self._refuse(send, int(value))
                return
        seen = 0

        async def limited() -> Message:
            nonlocal seen
            msg = await receive()
            if msg["type"] == "http.request":
                seen += len(msg.get("body", b""))
                if seen > self.limit:
                    raise _TooLarge(seen)
            return msg

        try:
            await self.app(scope, limited, send)
        except _TooLarge as exc:
            await self._refuse(send, exc.size)

    async def _refuse(self, send: Send, size: int) -> None:
        resp = problems.problem(
            413,
            "Payload too large",
            f"the request body has more than {self.limit} bytes ({size} seen)",
        )
        await send(
            {
                "type": "http.response.start",
                "status": 413,
                "headers": [(k.encode(), v.encode()) for k, v in resp.headers.items()],
            }
        )
        await send({"type": "http.response.body", "body": resp.body})


class _TooLarge(Exception):
    def __init__(self, size: int) -> None:
        self.size = size


def create_app(settings: Settings | None = None) -> FastAPI:
    """The application for ``settings`` (default: :func:`get_settings`)."""
    settings = settings or get_settings()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        from app.sparql import is_loopback
        from app.store import open_store, watch_remote
        from perception.size import warm_up

        if settings.sparql_update == "open" and not is_loopback(settings.bind_host):
            raise RuntimeError(
                "FITMEASURE_SPARQL_UPDATE=open is only allowed on a loopback address, "
                f"not {settings.bind_host}"
            )
        sys.setswitchinterval(settings.gil_switch_interval_s)
        kb, path, remote = await asyncio.to_thread(open_store, settings)
        holder = KBHolder(kb, path)
        app.state.kb = holder
        app.state.settings = settings
        app.state.remote = remote
        app.state.limiter = anyio.CapacityLimiter(settings.workers_threads)
        compute = None
        if settings.compute_processes > 0:
            from app.compute import ComputePool

            compute = ComputePool(settings.compute_processes)
            await asyncio.to_thread(compute.warm, kb, holder.generation)  # workers warm up
        else:
            await asyncio.to_thread(warm_up)  # the size kernels, for requests run in threads
        app.state.compute = compute
        watcher = None
        if remote is not None:
            app.state.refresh_remote = lambda: remote.refresh(holder)
            watcher = asyncio.create_task(watch_remote(remote, holder, settings.store_refresh_s))
        elif settings.watch_ontology and path is not None:
            watcher = asyncio.create_task(watch_ontology(holder))
        log.info("serving %d classes from %s", len(kb.classes), kb.source)
        try:
            yield
        finally:
            if compute is not None:
                await asyncio.to_thread(compute.close)
            if watcher is not None:
                watcher.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await watcher

    app = FastAPI(
        title="Fit to Measure",
        version="0.1.0",
        summary="Size-aware validation of object-recognition rankings against an OWL size "
        "knowledge graph.",
        lifespan=lifespan,
    )
    app.dependency_overrides[get_settings] = lambda: settings
    problems.install(app)
    metrics = Metrics()
    app.state.metrics = metrics

    @app.middleware("http")
    async def _observe(
        request: Request, call_next: Callable[[Request], Awaitable[Response]]
    ) -> Response:
        start = time.perf_counter()
        response = await call_next(request)
        route = request.scope.get("route")
        path = getattr(route, "path", "unmatched")
        metrics.observe(request.method, path, response.status_code, time.perf_counter() - start)
        return response

    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "PUT"],
            allow_headers=["*"],
        )
    app.add_middleware(BodyLimit, limit=settings.max_upload_bytes)

    from app import routes_ops, routes_v1, sparql

    app.include_router(routes_ops.router)
    app.include_router(routes_v1.router)
    app.include_router(sparql.router)
    _document_raw_bodies(app)
    return app


def _document_raw_bodies(app: FastAPI) -> None:
    """Add the schemas of bodies that routes read themselves (multipart or JSON)."""
    from fastapi.openapi.utils import get_openapi
    from pydantic.json_schema import models_json_schema

    from app.schemas import BatchIn, DetectionJSON

    def openapi() -> dict[str, Any]:
        if app.openapi_schema:
            return app.openapi_schema
        schema = get_openapi(
            title=app.title, version=app.version, summary=app.summary, routes=app.routes
        )
        _, defs = models_json_schema(
            [(BatchIn, "validation"), (DetectionJSON, "validation")],
            ref_template="#/components/schemas/{model}",
        )
        schema.setdefault("components", {}).setdefault("schemas", {}).update(defs["$defs"])
        app.openapi_schema = schema
        return schema

    app.openapi = openapi  # type: ignore[method-assign]
