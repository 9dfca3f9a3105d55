"""The robot-facing API: detections, classes, plausibility, thresholds."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

import anyio
from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import Response
from starlette.datastructures import UploadFile

from app.deps import current_kb
from app.detect import Answer, Limits, answer_batch, answer_json, answer_multipart
from app.problems import ServiceProblem
from app.schemas import (
    BatchOut,
    ClassesOut,
    ClassOut,
    DetectionOut,
    PlausibleOut,
)
from app.settings import Settings, get_settings
from reasoner.errors import InputTooLarge
from reasoner.kb import KBClass, KnowledgeBase
from reasoner.qualities import Area, AspectRatio, Feature, Thickness
from reasoner.validate import observed_codes

router = APIRouter(prefix="/v1", tags=["v1"])

KB = Annotated[KnowledgeBase, Depends(current_kb)]
SettingsDep = Annotated[Settings, Depends(get_settings)]

_MULTIPART_SCHEMA = {
    "type": "object",
    "required": ["depth", "detection"],
    "properties": {
        "depth": {"type": "string", "format": "binary", "description": "16-bit PNG depth crop"},
        "mask": {"type": "string", "format": "binary", "description": "8-bit PNG mask"},
        "rgb": {
            "type": "string",
            "format": "binary",
            "description": "RGB crop, ranked by the matcher when the detection has no ranking",
        },
        "detection": {
            "type": "string",
            "description": "JSON of DetectionIn: ranking, score_kind, intrinsics, ...",
        },
    },
}
_DETECTION_BODY = {
    "requestBody": {
        "required": True,
        "content": {
            "multipart/form-data": {"schema": _MULTIPART_SCHEMA},
            "application/json": {"schema": {"$ref": "#/components/schemas/DetectionJSON"}},
        },
    }
}


def _limits(settings: Settings) -> Limits:
    return Limits(
        max_pixels=settings.max_pixels,
        max_ranking=settings.max_ranking,
        matcher_support_dirs=tuple(str(p) for p in settings.matcher_support_dirs),
        matcher_model=str(settings.matcher_model) if settings.matcher_model else None,
        priors=settings.crop_priors(),
    )


def _over_budget(settings: Settings) -> ServiceProblem:
    return ServiceProblem(
        503, "Time budget exceeded", f"the request took longer than {settings.request_timeout_s} s"
    )


async def _in_thread(request: Request, settings: Settings, fn: Any, *args: Any) -> Any:
    """Run CPU-bound work off the event loop, within the request's time budget."""
    try:
        with anyio.fail_after(settings.request_timeout_s):
            return await anyio.to_thread.run_sync(
                fn, *args, limiter=request.app.state.limiter, abandon_on_cancel=True
            )
    except TimeoutError:
        raise _over_budget(settings) from None


async def _read_part(form: Any, name: str, limit: int) -> bytes | None:
    part = form.get(name)
    if part is None:
        return None
    if isinstance(part, UploadFile):
        data = await part.read(limit + 1)
    else:
        data = str(part).encode("latin-1", errors="replace")
    if len(data) > limit:
        raise InputTooLarge(f"the {name} part is larger than {limit} bytes")
    return data


@router.post(
    "/detections",
    summary="Validate one detection's ranking against the size of its depth crop",
    response_model=DetectionOut,
    openapi_extra=_DETECTION_BODY,
    responses={
        400: {"description": "Malformed request"},
        413: {"description": "Payload too large"},
        415: {"description": "Unsupported media type"},
        422: {"description": "Invalid detection"},
    },
)
async def post_detection(request: Request, kb: KB, settings: SettingsDep) -> Response:
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    config, limits = settings.reasoner_config(), _limits(settings)
    if ctype == "multipart/form-data":
        try:
            form = await request.form(
                max_files=4, max_fields=4, max_part_size=settings.max_upload_bytes
            )
        except Exception as exc:  # noqa: BLE001 - python-multipart raises several kinds
            raise ServiceProblem(
                400, "Malformed multipart body", str(exc) or type(exc).__name__
            ) from None
        depth = await _read_part(form, "depth", settings.max_upload_bytes)
        if depth is None:
            raise ServiceProblem(
                422, "Missing part", "the multipart body needs a 'depth' part (16-bit PNG)"
            )
        mask = await _read_part(form, "mask", settings.max_upload_bytes)
        rgb = await _read_part(form, "rgb", settings.max_upload_bytes)
        text = await _read_part(form, "detection", settings.max_upload_bytes)
        if text is None:
            raise ServiceProblem(
                422, "Missing part", "the multipart body needs a 'detection' part (JSON)"
            )
        job: tuple[Any, ...] = (
            answer_multipart,
            text.decode("utf-8", errors="replace"),
            depth,
            mask,
            config,
            limits,
            rgb,
        )
    elif ctype == "application/json":
        job = (answer_json, await request.body(), config, limits)
    else:
        raise ServiceProblem(
            415,
            "Unsupported media type",
            f"send multipart/form-data or application/json, not {ctype or 'no content type'}",
        )
    answer = await _compute(request, settings, kb, *job)
    if answer.corrected is not None:
        request.app.state.metrics.detection(answer.corrected)
    return Response(answer.body, status_code=answer.status, media_type=answer.media_type)


async def _compute(
    request: Request, settings: Settings, kb: KnowledgeBase, fn: Any, *args: Any
) -> Answer:
    """``fn(kb, *args)`` in the compute pool (or a thread), within the time budget."""
    compute = request.app.state.compute
    if compute is None:
        answer: Answer = await _in_thread(request, settings, fn, kb, *args)
        return answer
    try:
        generation = request.app.state.kb.generation
        return await asyncio.wait_for(
            compute.run(kb, generation, fn, *args), settings.request_timeout_s
        )
    except TimeoutError:
        raise _over_budget(settings) from None


@router.post(
    "/detections/batch",
    summary="Validate many detections in one request (JSON, base64 PNGs)",
    response_model=BatchOut,
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {"application/json": {"schema": {"$ref": "#/components/schemas/BatchIn"}}},
        }
    },
    responses={413: {"description": "Too many detections"}, 422: {"description": "Invalid batch"}},
)
async def post_batch(request: Request, kb: KB, settings: SettingsDep) -> Response:
    if request.headers.get("content-type", "").split(";")[0].strip().lower() != "application/json":
        raise ServiceProblem(415, "Unsupported media type", "send application/json")
    body = await request.body()
    config, limits = settings.reasoner_config(), _limits(settings)
    answer = await _compute(
        request, settings, kb, answer_batch, body, config, limits, settings.max_batch
    )
    return Response(answer.body, status_code=answer.status, media_type=answer.media_type)


@router.get(
    "/plausible",
    summary="Classes that admit the given qualitative sizes",
    response_model=PlausibleOut,
)
def plausible(
    kb: KB,
    area: Area | None = None,
    thickness: Thickness | None = None,
    flat: Annotated[bool | None, Query(description="true: flat, false: non-flat")] = None,
    aspect_ratio: AspectRatio | None = None,
) -> dict[str, list[str]]:
    observed = observed_codes(
        area=area.value if area else None,
        thickness=thickness.value if thickness else None,
        flat=flat,
        aspect_ratio=aspect_ratio.value if aspect_ratio else None,
    )
    return {"classes": kb.plausible(observed)}


def _class_out(cls: KBClass) -> dict[str, Any]:
    return {
        "label": cls.label,
        "name": cls.name,
        "iri": cls.iri,
        "index": cls.index,
        "admissible": {f.value: list(cls.admissible_codes(f)) for f in Feature},
        "measured_min_extent_m": list(cls.min_extent_m) if cls.min_extent_m else None,
        "measured_max_extent_m": list(cls.max_extent_m) if cls.max_extent_m else None,
    }


@router.get("/classes", summary="Every class with its admissible sizes", response_model=ClassesOut)
def classes(kb: KB) -> dict[str, Any]:
    return {"classes": [_class_out(kb.classes[label]) for label in kb.labels]}


@router.get("/classes/{label}", summary="One class", response_model=ClassOut, responses={404: {}})
def one_class(label: str, kb: KB) -> dict[str, Any]:
    cls = kb.classes.get(label)
    if cls is None:
        raise ServiceProblem(404, "Not found", f"no class {label!r}; GET /v1/classes lists them")
    return _class_out(cls)


@router.get("/thresholds", summary="The quantisation thresholds read from the ontology")
def thresholds(kb: KB) -> dict[str, Any]:
    return kb.thresholds.as_dict()
