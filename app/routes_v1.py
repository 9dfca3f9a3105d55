"""The robot-facing API: detections, classes, plausibility, thresholds."""

from __future__ import annotations

import json
from typing import Annotated, Any

import anyio
from fastapi import APIRouter, Depends, Query, Request
from pydantic import ValidationError
from starlette.datastructures import UploadFile

from app.deps import current_kb
from app.detect import Limits, b64decode, run_detection
from app.problems import ServiceProblem, problem_for
from app.schemas import (
    BatchIn,
    BatchOut,
    ClassesOut,
    ClassOut,
    DetectionIn,
    DetectionJSON,
    DetectionOut,
    PlausibleOut,
)
from app.settings import Settings, get_settings
from reasoner.errors import FitMeasureError, InputTooLarge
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
    return Limits(max_pixels=settings.max_pixels, max_ranking=settings.max_ranking)


async def _in_thread(request: Request, settings: Settings, fn: Any, *args: Any) -> Any:
    """Run CPU-bound work off the event loop, within the request's time budget."""
    try:
        with anyio.fail_after(settings.request_timeout_s):
            return await anyio.to_thread.run_sync(
                fn, *args, limiter=request.app.state.limiter, abandon_on_cancel=True
            )
    except TimeoutError:
        raise ServiceProblem(
            503,
            "Time budget exceeded",
            f"the request took longer than {settings.request_timeout_s} s",
        ) from None


def _parse_spec(text: str) -> DetectionIn:
    try:
        return DetectionIn.model_validate_json(text)
    except ValidationError as exc:
        raise _spec_problem(exc) from None


def _spec_problem(exc: ValidationError) -> ServiceProblem:
    errors = [
        {"loc": [str(p) for p in e["loc"]], "msg": e["msg"]} for e in exc.errors(include_url=False)
    ]
    detail = "; ".join(f"{'.'.join(e['loc']) or 'body'}: {e['msg']}" for e in errors)
    title = (
        "Malformed JSON"
        if any(str(e["msg"]).startswith("Invalid JSON") for e in errors)
        else "Invalid detection"
    )
    return ServiceProblem(
        422 if title == "Invalid detection" else 400, title, detail, errors=errors
    )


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
async def post_detection(request: Request, kb: KB, settings: SettingsDep) -> dict[str, Any]:
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    if ctype == "multipart/form-data":
        try:
            form = await request.form(
                max_files=3, max_fields=3, max_part_size=settings.max_upload_bytes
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
        text = form.get("detection")
        if text is None:
            raise ServiceProblem(
                422, "Missing part", "the multipart body needs a 'detection' part (JSON)"
            )
        if isinstance(text, UploadFile):
            text = (await text.read(settings.max_upload_bytes + 1)).decode(
                "utf-8", errors="replace"
            )
        spec = _parse_spec(str(text))
    elif ctype == "application/json":
        body = await request.body()
        try:
            full = DetectionJSON.model_validate_json(body)
        except ValidationError as exc:
            raise _spec_problem(exc) from None
        depth = b64decode(full.depth_png_base64, "depth_png_base64")
        mask = b64decode(full.mask_png_base64, "mask_png_base64") if full.mask_png_base64 else None
        spec = full
    else:
        raise ServiceProblem(
            415,
            "Unsupported media type",
            f"send multipart/form-data or application/json, not {ctype or 'no content type'}",
        )
    result = await _in_thread(
        request,
        settings,
        run_detection,
        kb,
        spec,
        depth,
        mask,
        settings.reasoner_config(),
        _limits(settings),
    )
    request.app.state.metrics.detection(result["corrected"])
    return result


def _run_batch(kb: KnowledgeBase, batch: BatchIn, settings: Settings) -> dict[str, Any]:
    results = []
    config, limits = settings.reasoner_config(), _limits(settings)
    for i, det in enumerate(batch.detections):
        try:
            depth = b64decode(det.depth_png_base64, "depth_png_base64")
            mask = (
                b64decode(det.mask_png_base64, "mask_png_base64") if det.mask_png_base64 else None
            )
            results.append(
                {"index": i, "result": run_detection(kb, det, depth, mask, config, limits)}
            )
        except FitMeasureError as exc:
            results.append({"index": i, "problem": json.loads(bytes(problem_for(exc).body))})
    return {"results": results}


@router.post(
    "/detections/batch",
    summary="Validate many detections in one request (JSON, base64 PNGs)",
    response_model=BatchOut,
    responses={413: {"description": "Too many detections"}, 422: {"description": "Invalid batch"}},
)
async def post_batch(
    request: Request, batch: BatchIn, kb: KB, settings: SettingsDep
) -> dict[str, Any]:
    if len(batch.detections) > settings.max_batch:
        raise InputTooLarge(
            f"the batch has {len(batch.detections)} detections, "
            f"more than the limit {settings.max_batch}"
        )
    out = await _in_thread(request, settings, _run_batch, kb, batch, settings)
    for item in out["results"]:
        if "result" in item:
            request.app.state.metrics.detection(item["result"]["corrected"])
    return out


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
