"""A FastAPI endpoint that only reads the detection multipart payload: the load test's baseline."""

from __future__ import annotations

from fastapi import FastAPI, Request

app = FastAPI()


@app.post("/v1/detections")
async def read_only(request: Request) -> dict[str, int]:
    form = await request.form()
    depth = await form["depth"].read()  # type: ignore[union-attr]
    detection = form["detection"]
    return {"depth_bytes": len(depth), "detection_chars": len(str(detection))}
