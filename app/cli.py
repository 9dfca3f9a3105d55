"""The ``fitmeasure`` command. Each command imports what it needs when it runs."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer

from reasoner.errors import FitMeasureError

app = typer.Typer(
    help="Fit to Measure: size-aware validation of object-recognition rankings.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)
ontology_app = typer.Typer(help="Build and check size ontologies.", no_args_is_help=True)
app.add_typer(ontology_app, name="ontology")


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
    os.environ.setdefault("FITMEASURE_BIND_HOST", host)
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


def main() -> None:
    """Entry point of the ``fitmeasure`` command."""
    try:
        app()
    except FitMeasureError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(1)
