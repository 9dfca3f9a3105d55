"""The ``fitmeasure`` command. Each command imports what it needs when it runs."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from reasoner.errors import FitMeasureError

if TYPE_CHECKING:
    from reasoner.dataset import Detection

app = typer.Typer(
    help="Fit to Measure: size-aware validation of object-recognition rankings.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
ontology_app = typer.Typer(help="Build and check size ontologies.", no_args_is_help=True)
app.add_typer(ontology_app, name="ontology")
plot_app = typer.Typer(help="Figures as PNG or SVG (by the file's suffix).", no_args_is_help=True)
app.add_typer(plot_app, name="plot")
matcher_app = typer.Typer(
    help="The optional image matcher (needs the 'matcher' extra).", no_args_is_help=True
)
app.add_typer(matcher_app, name="matcher")


def _fail(message: str, code: int = 1) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def _load_kb(path: Path | None):  # type: ignore[no-untyped-def]
    from app.settings import get_settings
    from reasoner.kb import KnowledgeBase

    try:
        return KnowledgeBase.from_path(path or get_settings().ontology)
    except FitMeasureError as exc:
        _fail(str(exc))


@app.command()
def serve(
    host: Annotated[str, typer.Option(help="Address to bind.")] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="Port to bind.")] = 8000,
    ontology: Annotated[Path | None, typer.Option(help="Ontology to serve (Turtle).")] = None,
    workers: Annotated[int, typer.Option(help="uvicorn worker processes.")] = 1,
    log_level: Annotated[str, typer.Option(help="uvicorn log level.")] = "info",
) -> None:
    """Run the HTTP service with uvicorn."""
    import os

    import uvicorn

    if ontology is not None:
        if not ontology.exists():
            _fail(f"no ontology at {ontology}")
        os.environ["FITMEASURE_ONTOLOGY"] = str(ontology.resolve())
    os.environ["FITMEASURE_BIND_HOST"] = host
    uvicorn.run(
        "app.main:create_app",
        factory=True,
        host=host,
        port=port,
        workers=workers,
        log_level=log_level,
    )


@app.command()
def plausible(
    area: Annotated[str | None, typer.Option(help="XS, small, medium, large or XL.")] = None,
    thickness: Annotated[str | None, typer.Option(help="flat, thin, thick or bulky.")] = None,
    flat: Annotated[bool | None, typer.Option("--flat/--non-flat", help="Flat or not.")] = None,
    aspect_ratio: Annotated[str | None, typer.Option(help="TTW, WTT or EQ.")] = None,
    ontology: Annotated[Path | None, typer.Option(help="Ontology (default: bundled).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """List the classes that admit the given qualitative sizes (any subset)."""
    from reasoner.validate import observed_codes

    kb = _load_kb(ontology)
    try:
        observed = observed_codes(
            area=area, thickness=thickness, flat=flat, aspect_ratio=aspect_ratio
        )
    except FitMeasureError as exc:
        _fail(str(exc), 2)
    classes = kb.sparql_plausible(observed)
    if as_json:
        typer.echo(json.dumps({"classes": classes}))
    else:
        typer.echo("\n".join(classes))


@ontology_app.command("build")
def ontology_build(
    catalogue: Annotated[Path, typer.Argument(help="Catalogue JSON in the KMi form.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Turtle file to write.")],
    csv: Annotated[
        Path | None, typer.Option("--csv", help="Manual CSV with measured ranges.")
    ] = None,
    index: Annotated[Path | None, typer.Option(help="class_to_index.json.")] = None,
    iri: Annotated[str | None, typer.Option(help="Ontology IRI (default: the KMi one).")] = None,
    prefix: Annotated[str, typer.Option(help="Prefix for the domain's classes.")] = "kmi",
    title: Annotated[str | None, typer.Option(help="Ontology title.")] = None,
) -> None:
    """Turn a size catalogue into an OWL 2 DL ontology in Turtle."""
    import dataclasses

    from reasoner.catalogue import read_catalogue
    from reasoner.ontology_build import KMI_METADATA, build_turtle

    try:
        entries = read_catalogue(catalogue, csv, index)
    except FitMeasureError as exc:
        _fail(str(exc))
    meta = KMI_METADATA
    if iri or title or prefix != "kmi":
        meta = dataclasses.replace(
            meta,
            iri=iri or meta.iri,
            prefix=prefix,
            title=title or f"Object sizes from {catalogue.name}",
            source=str(catalogue.name),
            description=f"Typical qualitative sizes of {len(entries)} classes, built from "
            f"{catalogue.name}.",
        )
    out.write_text(build_turtle(entries, meta))
    typer.echo(f"wrote {out}: {len(entries)} classes")


@ontology_app.command("check")
def ontology_check(
    path: Annotated[Path | None, typer.Argument(help="Ontology (default: bundled).")] = None,
    catalogue: Annotated[Path | None, typer.Option(help="Catalogue JSON to compare with.")] = None,
    index: Annotated[
        Path | None, typer.Option(help="class_to_index.json for the catalogue.")
    ] = None,
    skip_reasoner: Annotated[bool, typer.Option(help="Skip the OWL API and HermiT.")] = False,
) -> None:
    """Report parse errors, OWL 2 DL violations, inconsistency and catalogue mismatches."""
    from app.settings import get_settings
    from reasoner.catalogue import read_catalogue
    from reasoner.owlcheck import catalogue_mismatches, dl_profile, hermit

    target = path or get_settings().ontology
    kb = _load_kb(target)
    problems: list[str] = []
    typer.echo(f"{target}: parsed, {len(kb.store)} triples, {len(kb.classes)} classes")
    if not skip_reasoner:
        try:
            report = dl_profile(target)
            typer.echo(
                "OWL API OWL 2 DL profile: "
                + ", ".join(f"{k} {v}" for k, v in report.counts.items())
            )
            problems += [f"OWL 2 DL: {v}" for v in report.violations]
            verdict = hermit(target)
            typer.echo(
                f"HermiT: {'consistent' if verdict.consistent else 'INCONSISTENT'}, "
                f"{len(verdict.unsatisfiable)} unsatisfiable classes"
            )
            if not verdict.consistent:
                problems.append(f"HermiT: inconsistent: {verdict.message}")
            problems += [f"HermiT: unsatisfiable class {c}" for c in verdict.unsatisfiable]
        except FitMeasureError as exc:
            problems.append(str(exc))
    if catalogue is not None:
        if index is None and (catalogue.parent / "class_to_index.json").exists():
            index = catalogue.parent / "class_to_index.json"
        mism = catalogue_mismatches(kb, read_catalogue(catalogue, None, index))
        typer.echo(f"catalogue {catalogue.name}: {len(mism)} mismatches")
        problems += mism
    for p in problems:
        typer.echo(f"problem: {p}", err=True)
    if problems:
        raise typer.Exit(1)
    typer.echo("ok")


def _read_dataset(
    path: Path,
    ontology: Path | None = None,
    preds: Path | None = None,
    baseline: str = "k-net",
    allow_pickle: bool = False,
) -> list[Detection]:
    from reasoner.dataset import read_dataset

    try:
        if (path / "test-imgs.txt").exists():
            kb = _load_kb(ontology)
            index = {c.index: c.label for c in kb.classes.values() if c.index is not None}
            return list(
                read_dataset(
                    path, index, predictions=preds, baseline=baseline, allow_pickle=allow_pickle
                )
            )
        return list(read_dataset(path))
    except FitMeasureError as exc:
        _fail(str(exc))
        raise  # unreachable: _fail exits


def _priors(
    bbox_margin: float | None = None,
    polygon_margin: float | None = None,
    truncation: float | None = None,
    bbox_margin_px: float | None = None,
    polygon_margin_px: float | None = None,
) -> Any:
    """The size priors of the settings (FITMEASURE_SIZE_*), with the options' overrides."""
    from app.settings import get_settings
    from perception.size import CropPriors

    base = get_settings().crop_priors()
    try:
        return CropPriors(
            base.bbox_margin if bbox_margin is None else bbox_margin,
            base.polygon_margin if polygon_margin is None else polygon_margin,
            base.truncation if truncation is None else truncation,
            base.bbox_margin_px if bbox_margin_px is None else bbox_margin_px,
            base.polygon_margin_px if polygon_margin_px is None else polygon_margin_px,
        )
    except FitMeasureError as exc:
        _fail(str(exc), 2)


def _progress_estimates(
    dets: list[Detection], method: str, workers: int | None, priors: Any = None
) -> list[Any]:
    from app.batch import estimate_all

    priors = priors if priors is not None else _priors()
    with typer.progressbar(length=len(dets), label="estimating sizes", file=sys.stderr) as bar:
        return estimate_all(dets, method, workers, progress=bar.update, priors=priors)


@app.command()
def estimate(
    depth: Annotated[Path | None, typer.Argument(help="16-bit PNG depth crop.")] = None,
    depth_scale: Annotated[float, typer.Option(help="Depth units per metre.")] = 1000.0,
    fx: Annotated[
        float | None, typer.Option(help="Focal length x (px); default KMi Astra.")
    ] = None,
    fy: Annotated[float | None, typer.Option(help="Focal length y (px).")] = None,
    cx: Annotated[float | None, typer.Option(help="Principal point x (px).")] = None,
    cy: Annotated[float | None, typer.Option(help="Principal point y (px).")] = None,
    width: Annotated[int | None, typer.Option(help="Frame width (px).")] = None,
    height: Annotated[int | None, typer.Option(help="Frame height (px).")] = None,
    crop: Annotated[
        tuple[int, int, int, int] | None, typer.Option(help="x0 y0 x1 y1 of the crop in the frame.")
    ] = None,
    region: Annotated[str, typer.Option(help="polygon or bbox.")] = "polygon",
    mask: Annotated[Path | None, typer.Option(help="8-bit PNG mask.")] = None,
    method: Annotated[str, typer.Option(help="default or paper.")] = "default",
    dataset: Annotated[Path | None, typer.Option(help="A detections.jsonl split folder.")] = None,
    out: Annotated[Path | None, typer.Option(help="JSON lines to write (with --dataset).")] = None,
    workers: Annotated[int | None, typer.Option(help="Processes (default: all cores).")] = None,
    bbox_margin: Annotated[
        float | None, typer.Option(help="How far a bbox runs past its object, each side (0.06).")
    ] = None,
    polygon_margin: Annotated[
        float | None, typer.Option(help="How far a polygon runs past it, each side (0.01).")
    ] = None,
    bbox_margin_px: Annotated[
        float | None, typer.Option(help="... and in pixels, each side (0).")
    ] = None,
    polygon_margin_px: Annotated[
        float | None, typer.Option(help="... and in pixels, each side (1).")
    ] = None,
    truncation: Annotated[
        float | None, typer.Option(help="Extension of an object cut by the frame, a side (0.2).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Estimate an object's size from one depth crop, or from every crop of a dataset.

    The default method takes a region's typical margin off where depth cannot tell where
    the object ends, and extends an object cut by the frame border (see CropPriors); set the
    priors to 0 for tight masks and no extrapolation.
    """
    from perception.camera import KMI_ASTRA, Intrinsics
    from perception.depth import decode_depth_png, decode_mask_png

    if method not in ("default", "paper"):
        _fail("--method is default or paper", 2)
    if dataset is not None:
        if out is None:
            _fail("--dataset needs --out FILE.jsonl", 2)
            return
        dets = _read_dataset(dataset)
        priors = _priors(bbox_margin, polygon_margin, truncation, bbox_margin_px, polygon_margin_px)
        results = _progress_estimates(dets, method, workers, priors)
        errors = 0
        with out.open("w") as fh:
            for det, res in zip(dets, results, strict=True):
                if isinstance(res, str):
                    errors += 1
                    fh.write(json.dumps({"id": det.id, "error": res}) + "\n")
                else:
                    fh.write(json.dumps({"id": det.id, "estimate": res.as_dict()}) + "\n")
        typer.echo(f"wrote {out}: {len(dets) - errors} estimates, {errors} errors", err=True)
        return
    if depth is None:
        _fail("give a depth PNG or --dataset DIR", 2)
        return
    k = KMI_ASTRA
    try:
        intr = Intrinsics(
            fx if fx is not None else k.fx,
            fy if fy is not None else k.fy,
            cx if cx is not None else k.cx,
            cy if cy is not None else k.cy,
            width or k.width,
            height or k.height,
        )
        arr = decode_depth_png(depth.read_bytes(), 4096 * 4096)
        m = decode_mask_png(mask.read_bytes(), arr.shape, 4096 * 4096) if mask else None
        if method == "paper":
            from perception.paper import estimate_size_paper

            est = estimate_size_paper(arr, depth_scale, intr, crop, m, region)
        else:
            from perception.size import estimate_size

            priors = _priors(
                bbox_margin, polygon_margin, truncation, bbox_margin_px, polygon_margin_px
            )
            est = estimate_size(arr, depth_scale, intr, crop, m, region, priors)
    except (FitMeasureError, OSError) as exc:
        _fail(str(exc))
        return
    if as_json:
        typer.echo(json.dumps(est.as_dict()))
    else:
        dims = " x ".join(f"{d:.3f}" for d in est.dims_m)
        typer.echo(
            f"extents {dims} m; front area {est.front_area_m2:.4f} m²; depth {est.depth_m:.3f} m"
        )
        typer.echo(
            f"points {est.points_used}/{est.points_total}; flags: {', '.join(est.flags) or '-'}"
        )


def _config(
    features: str | None,
    mode: str | None,
    epsilon: float | None,
    min_count: int | None,
    k: int | None,
) -> Any:
    import dataclasses

    from app.settings import get_settings
    from reasoner.pipeline import Mode
    from reasoner.qualities import FeatureSet
    from reasoner.selection import SelectionRule

    base = get_settings().reasoner_config()
    rule = base.rule
    try:
        rule = SelectionRule(
            epsilon if epsilon is not None else rule.epsilon,
            min_count or rule.min_count,
            k or rule.k,
        )
        return dataclasses.replace(
            base,
            features=FeatureSet(features) if features else base.features,
            mode=Mode(mode) if mode else base.mode,
            rule=rule,
        )
    except ValueError as exc:
        _fail(str(exc), 2)


@app.command()
def evaluate(
    dataset: Annotated[Path, typer.Argument(help="detections.jsonl folder or the paper's layout.")],
    scenario: Annotated[str, typer.Option(help="selected, best or worst.")] = "selected",
    features: Annotated[str | None, typer.Option(help="area, area+flat, area+thin, ...")] = None,
    mode: Annotated[str | None, typer.Option(help="hard or soft.")] = None,
    epsilon: Annotated[float | None, typer.Option(help="Selection ε.")] = None,
    min_count: Annotated[int | None, typer.Option(help="Selection i.")] = None,
    k: Annotated[int | None, typer.Option(help="Selection K.")] = None,
    method: Annotated[str, typer.Option(help="Size estimator: default or paper.")] = "default",
    predictions: Annotated[
        Path | None, typer.Option(help="JSON lines of validated rankings.")
    ] = None,
    json_out: Annotated[
        Path | None, typer.Option("--json", help="Write the numbers as JSON.")
    ] = None,
    all_tables: Annotated[
        bool, typer.Option("--tables/--no-tables", help="Every feature set x scenario x mode.")
    ] = True,
    ontology: Annotated[Path | None, typer.Option(help="Ontology (default: bundled).")] = None,
    workers: Annotated[int | None, typer.Option(help="Processes (default: all cores).")] = None,
    preds: Annotated[
        Path | None, typer.Option(help="Paper layout: folder of test_predictions_*.npy.")
    ] = None,
    baseline: Annotated[
        str, typer.Option(help="Paper layout: which model's predictions.")
    ] = "k-net",
    allow_pickle: Annotated[
        bool, typer.Option(help="Paper layout: unpickle trusted prediction files.")
    ] = False,
) -> None:
    """Reproduce the paper's tables on a dataset; write the chosen configuration's predictions."""
    from app.batch import run_config, score_outcomes
    from app.evaluate import render, size_accuracy, table, write_predictions
    from reasoner.selection import Scenario

    kb = _load_kb(ontology)
    config = _config(features, mode, epsilon, min_count, k)
    try:
        chosen_scenario = Scenario(scenario)
    except ValueError:
        _fail(f"--scenario is one of {', '.join(s.value for s in Scenario)}", 2)
        return
    dets = _read_dataset(dataset, ontology, preds, baseline, allow_pickle)
    if not dets:
        _fail(f"{dataset} holds no detection")
    unlabelled = [d.id for d in dets if not d.label]
    if unlabelled:
        _fail(f"{len(unlabelled)} detections have no true label (first: {unlabelled[0]})")
    estimates = _progress_estimates(dets, method, workers)
    failed = sum(isinstance(e, str) for e in estimates)
    if failed:
        typer.echo(
            f"warning: {failed} detections have no size estimate; they keep their ML ranking",
            err=True,
        )
    outcomes = run_config(kb, dets, estimates, config, chosen_scenario)
    chosen = score_outcomes(dets, outcomes)
    if all_tables:
        rows = table(kb, dets, estimates, config)
    else:
        from app.batch import Row, ml_scores

        rows = [
            Row("ML ranking", None, None, None, ml_scores(dets)),
            Row(
                f"Hybrid ({config.features.value})",
                config.features.value,
                chosen_scenario.value,
                config.mode.value,
                chosen,
            ),
        ]
    default = (config.features.value, chosen_scenario.value, config.mode.value)
    render(rows, default, sys.stdout)
    sizes = size_accuracy(kb, dets, estimates)
    if sizes is not None:
        typer.echo(
            f"\nsize ({sizes.n} detections with true sizes): "
            f"area-bin accuracy {sizes.area_bin_acc:.3f}, "
            f"thickness-bin accuracy {sizes.thickness_bin_acc:.3f}, "
            f"median relative front-area error {sizes.median_rel_area_error:.3f}"
        )
    typer.echo(
        f"\nchosen: features {config.features.value}, scenario {chosen_scenario.value}, "
        f"mode {config.mode.value}, "
        f"epsilon {config.rule.epsilon:g}, i {config.rule.min_count}, K {config.rule.k}: "
        f"weighted F1 {chosen.f1_weighted:.3f} (ML {rows[0].scores.f1_weighted:.3f})"
    )
    if predictions is not None:
        write_predictions(predictions, dets, estimates, outcomes)
        typer.echo(f"wrote {predictions}", err=True)
    if json_out is not None:
        doc = {
            "dataset": str(dataset),
            "n": len(dets),
            "estimator": method,
            "chosen": {
                "features": config.features.value,
                "scenario": chosen_scenario.value,
                "mode": config.mode.value,
                "epsilon": config.rule.epsilon,
                "min_count": config.rule.min_count,
                "k": config.rule.k,
                **chosen.as_dict(),
            },
            "ml": rows[0].scores.as_dict(),
            "rows": [r.as_dict() for r in rows],
            "size": sizes.as_dict() if sizes else None,
        }
        json_out.write_text(json.dumps(doc, indent=2))
        typer.echo(f"wrote {json_out}", err=True)


@app.command()
def tune(
    dataset: Annotated[Path, typer.Argument(help="detections.jsonl folder.")],
    features: Annotated[str | None, typer.Option(help="Feature set to tune for.")] = None,
    mode: Annotated[str | None, typer.Option(help="hard or soft.")] = None,
    folds: Annotated[int, typer.Option(help="Cross-validation folds.")] = 5,
    thresholds: Annotated[
        bool, typer.Option(help="Also search a scale of the area thresholds.")
    ] = False,
    write_env: Annotated[
        Path | None, typer.Option(help="Write FITMEASURE_* settings here.")
    ] = None,
    write_ontology: Annotated[
        Path | None, typer.Option(help="Write the ontology with scaled area thresholds here.")
    ] = None,
    ontology: Annotated[Path | None, typer.Option(help="Ontology (default: bundled).")] = None,
) -> None:
    """Search ε, i (and an area-threshold scale) for the best weighted F1, cross-validated."""
    from app.tune import tune as run_tune

    if folds < 2:
        _fail("--folds must be at least 2", 2)
    kb = _load_kb(ontology)
    config = _config(features, mode, None, None, None)
    dets = _read_dataset(dataset)
    estimates = _progress_estimates(dets, "default", None)
    scales = (0.7, 0.8, 0.9, 1.0, 1.12, 1.25, 1.4) if thresholds else (1.0,)
    with typer.progressbar(length=len(scales), label="searching", file=sys.stderr) as bar:
        res = run_tune(kb, dets, estimates, config, folds, scales, progress=bar.update)
    typer.echo(
        f"epsilon {res.epsilon:.4g}, i {res.min_count}, K {res.k}, "
        f"area thresholds x{res.area_scale:g}: "
        f"weighted F1 {res.train_f1_weighted:.3f} on all data, "
        f"{res.heldout_f1_weighted:.3f} held out "
        f"({res.folds}-fold), ML ranking {res.ml_f1_weighted:.3f} "
        f"(features {config.features.value}, mode {config.mode.value})"
    )
    if write_env is not None:
        write_env.write_text(
            f"FITMEASURE_EPSILON={res.epsilon:.6g}\nFITMEASURE_MIN_COUNT={res.min_count}\n"
            f"FITMEASURE_TOP_K={res.k}\nFITMEASURE_FEATURES={config.features.value}\n"
            f"FITMEASURE_MODE={config.mode.value}\n"
        )
        typer.echo(f"wrote {write_env}")
    if write_ontology is not None:
        from reasoner.ontology_edit import scale_area_thresholds

        source = ontology or __import__("app.settings", fromlist=["x"]).get_settings().ontology
        write_ontology.write_text(scale_area_thresholds(Path(source).read_text(), res.area_scale))
        typer.echo(f"wrote {write_ontology}")


@plot_app.command("size-plane")
def plot_size_plane(
    out: Annotated[Path, typer.Option("-o", "--out", help="PNG or SVG to write.")],
    ontology: Annotated[Path | None, typer.Option(help="Ontology (default: bundled).")] = None,
) -> None:
    """The paper's Figure 1 from the ontology: classes on the area x thickness plane."""
    from app.plots import size_plane

    size_plane(_load_kb(ontology), out)
    typer.echo(f"wrote {out}")


@plot_app.command("detection")
def plot_detection(
    dataset: Annotated[Path, typer.Argument(help="detections.jsonl folder.")],
    detection_id: Annotated[str, typer.Argument(help="The detection's id.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="PNG or SVG to write.")],
) -> None:
    """One detection's depth crop beside its point cloud with the estimated box."""
    from app.plots import detection
    from perception.camera import KMI_ASTRA, Intrinsics
    from perception.depth import decode_depth_png

    dets = {d.id: d for d in _read_dataset(dataset)}
    det = dets.get(detection_id)
    if det is None:
        _fail(f"no detection {detection_id!r} in {dataset}")
        return
    depth = decode_depth_png(det.depth_path.read_bytes(), 4096 * 4096)
    intr = Intrinsics(**det.intrinsics) if det.intrinsics else KMI_ASTRA  # type: ignore[arg-type]
    detection(
        depth,
        out,
        f"{det.id} ({det.label or 'unlabelled'})",
        depth_scale=det.depth_scale,
        intrinsics=intr,
        crop_xyxy=det.crop_xyxy,
        region=det.region,
    )
    typer.echo(f"wrote {out}")


@plot_app.command("confusion")
def plot_confusion(
    dataset: Annotated[Path, typer.Argument(help="detections.jsonl folder.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="PNG or SVG to write.")],
    scenario: Annotated[str, typer.Option(help="selected, best or worst.")] = "selected",
) -> None:
    """Top-1 confusion per class before and after validation (default configuration)."""
    from app.batch import run_config
    from app.plots import confusion
    from reasoner.selection import Scenario

    kb = _load_kb(None)
    config = _config(None, None, None, None, None)
    dets = _read_dataset(dataset)
    estimates = _progress_estimates(dets, "default", None)
    outcomes = run_config(kb, dets, estimates, config, Scenario(scenario))
    after = [
        (o.ranking if o else d.ranking).top1.label for d, o in zip(dets, outcomes, strict=True)
    ]
    confusion([d.label or "" for d in dets], [d.ranking.top1.label for d in dets], after, out)
    typer.echo(f"wrote {out}")


@app.command()
def detect(
    depth: Annotated[Path, typer.Argument(help="16-bit PNG depth crop.")],
    ranking: Annotated[
        Path, typer.Option(help="JSON: a list of {label, score}, or {ranking: [...]}")
    ],
    server: Annotated[str, typer.Option(help="Service URL.")] = "http://127.0.0.1:8000",
    mask: Annotated[Path | None, typer.Option(help="8-bit PNG mask.")] = None,
    score_kind: Annotated[str, typer.Option(help="distance or similarity.")] = "distance",
    crop: Annotated[tuple[int, int, int, int] | None, typer.Option(help="x0 y0 x1 y1.")] = None,
    region: Annotated[str, typer.Option(help="polygon or bbox.")] = "polygon",
    depth_scale: Annotated[float, typer.Option(help="Depth units per metre.")] = 1000.0,
) -> None:
    """Send one detection to a running service and print its answer (JSON)."""
    import httpx

    from app.client import FitMeasureClient
    from app.client import FitMeasureError as ClientError

    try:
        doc = json.loads(ranking.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        _fail(f"cannot read the ranking: {exc}", 2)
        return
    entries = doc["ranking"] if isinstance(doc, dict) else doc
    try:
        with FitMeasureClient(server) as client:
            answer = client.detect(
                depth.read_bytes(),
                entries,
                mask.read_bytes() if mask else None,
                score_kind=score_kind,
                crop_xyxy=list(crop) if crop else None,
                region=region,
                depth_scale=depth_scale,
            )
    except ClientError as exc:
        _fail(str(exc))
        return
    except (httpx.HTTPError, OSError) as exc:
        _fail(f"cannot reach {server}: {exc}")
        return
    typer.echo(json.dumps(answer, indent=2))


def _matcher(
    model: Path | None, backbone: str, backbone_checkpoint: Path | None, support_dirs: list[Path]
) -> Any:
    """The matcher, its support set and the set's (cached) embeddings."""
    from perception.matcher import Matcher, SupportSet

    if model is not None:
        m = Matcher.from_checkpoint(model)
    else:
        m = Matcher.baseline(backbone_checkpoint, backbone)
    support = SupportSet.from_dirs(support_dirs)
    return m, support, m.support_embeddings(support)


SupportDirs = Annotated[
    list[Path], typer.Option("--support-dir", help="Support images, one folder per class.")
]
ModelOpt = Annotated[Path | None, typer.Option(help="A trained N-net/K-net checkpoint.")]
BackboneOpt = Annotated[str, typer.Option(help="efficientnet-lite0 or resnet50.")]
BackboneCheckpointOpt = Annotated[Path | None, typer.Option(help="ResNet-50 weights.")]


@matcher_app.command("rank")
def matcher_rank(
    images: Annotated[list[Path], typer.Argument(help="Images to rank.")],
    support_dir: SupportDirs,
    model: ModelOpt = None,
    backbone: BackboneOpt = "efficientnet-lite0",
    backbone_checkpoint: BackboneCheckpointOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="JSON lines.")] = False,
) -> None:
    """Rank each image against every support image (L2 distance, best first)."""
    from perception.matcher import dump_rankings, load_rgb

    try:
        m, support, emb = _matcher(model, backbone, backbone_checkpoint, support_dir)
        rankings = m.rank([load_rgb(p) for p in images], support, emb)
    except FitMeasureError as exc:
        _fail(str(exc))
        return
    if as_json:
        typer.echo(dump_rankings(images, rankings))
        return
    for img, r in zip(images, rankings, strict=True):
        top = ", ".join(f"{e['label']} {e['score']:.3f}" for e in r[:5])
        typer.echo(f"{img}: {top}")


@matcher_app.command("eval")
def matcher_eval(
    query_dir: Annotated[Path, typer.Argument(help="Labelled query images, one folder per class.")],
    support_dir: SupportDirs,
    model: ModelOpt = None,
    backbone: BackboneOpt = "efficientnet-lite0",
    backbone_checkpoint: BackboneCheckpointOpt = None,
) -> None:
    """Top-1 and top-5 accuracy by class of the matcher on labelled query images."""
    from perception.matcher import image_folder, load_rgb, topk_by_class

    try:
        m, support, emb = _matcher(model, backbone, backbone_checkpoint, support_dir)
        paths, labels = image_folder(query_dir)
        rankings = m.rank([load_rgb(p) for p in paths], support, emb)
    except FitMeasureError as exc:
        _fail(str(exc))
        return
    typer.echo(
        f"{m.name}: {len(paths)} queries, {len(support.paths)} support images: "
        f"top-1 {topk_by_class(rankings, labels, 1):.3f}, "
        f"top-5 {topk_by_class(rankings, labels, 5):.3f}"
    )


@matcher_app.command("train")
def matcher_train(
    support_dir: SupportDirs,
    train_dir: Annotated[
        Path, typer.Option(help="Robot images for training, one folder per class.")
    ],
    val_dir: Annotated[Path, typer.Option(help="Robot images for validation.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Checkpoint to write.")] = Path(
        "matcher.pt"
    ),
    kind: Annotated[str, typer.Option(help="knet or nnet.")] = "knet",
    epochs: Annotated[int, typer.Option(help="Most epochs.")] = 30,
    patience: Annotated[int, typer.Option(help="Early stopping patience (epochs).")] = 5,
    batch_size: Annotated[int, typer.Option(help="Triplets per batch.")] = 16,
    lr: Annotated[float, typer.Option(help="Adam learning rate of the two branches.")] = 1e-4,
    head_lr: Annotated[float, typer.Option(help="K-net: learning rate of the classifier.")] = 1e-3,
    image_size: Annotated[int, typer.Option(help="Input size in pixels.")] = 224,
) -> None:
    """Train N-net or K-net with triplets (most similar positive, hardest negative)."""
    from perception.nets import EpochReport, TrainConfig, train

    cfg = TrainConfig(
        kind=kind,
        epochs=epochs,
        patience=patience,
        batch_size=batch_size,
        lr=lr,
        head_lr=head_lr,
        image_size=image_size,
    )

    with typer.progressbar(length=epochs, label=f"training {kind}", file=sys.stderr) as bar:

        def report(r: EpochReport) -> None:
            bar.update(1)
            mark = " *" if r.improved else ""
            typer.echo(
                f"\nepoch {r.epoch}: train loss {r.train_loss:.4f}, val loss {r.val_loss:.4f}, "
                f"{r.seconds:.1f} s{mark}",
                err=True,
            )

        try:
            reports = train(support_dir, train_dir, val_dir, out, cfg, report)
        except FitMeasureError as exc:
            _fail(str(exc))
            return
    best = min(reports, key=lambda r: r.val_loss)
    total = sum(r.seconds for r in reports)
    typer.echo(
        f"wrote {out}: best epoch {best.epoch} (val loss {best.val_loss:.4f}), {total:.0f} s"
    )


def main() -> None:
    """Entry point of the ``fitmeasure`` command."""
    try:
        app()
    except FitMeasureError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(1)
