"""The checks Protégé users rely on: the OWL API's OWL 2 DL profile and HermiT.

* :func:`dl_profile` runs the OWL API (Debian's ``libowlapi-java``, the library Protégé is
  built on) through a small Java tool shipped with the package, compiled on first use.
* :func:`resave_with_owlapi` loads and saves an ontology as Turtle through the OWL API, which
  is what Protégé's *Save* does (it re-sorts lists and drops ``#`` comments).
* :func:`hermit` asks HermiT, through owlready2, whether the ontology is consistent and
  which classes are unsatisfiable. owlready2 cannot read Turtle, so it gets N-Triples.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path

import pyoxigraph as ox

from reasoner.catalogue import CatalogueEntry
from reasoner.errors import OntologyError
from reasoner.kb import SUFFIX_FORMATS, KnowledgeBase, code_of
from reasoner.qualities import Feature

OWLAPI_JAR_DIR = Path(os.environ.get("FITMEASURE_JAVA_DIR", "/usr/share/java"))
_JAVA_SOURCE = "OntologyTool.java"
# The OWL API logs through slf4j; keep exactly one binding (the silent one) on the classpath.
_EXCLUDED_JARS = re.compile(r"slf4j-(log4j12|jcl|jdk14|simple|reload4j)|maven3-slf4j-provider")


@dataclass(frozen=True)
class ProfileReport:
    """What the OWL API's OWL 2 DL profile checker said."""

    violations: list[str]
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def in_profile(self) -> bool:
        return not self.violations


@dataclass(frozen=True)
class ReasonerReport:
    """What HermiT said."""

    consistent: bool
    unsatisfiable: list[str]
    message: str = ""


def _classpath() -> str:
    if not (OWLAPI_JAR_DIR / "owlapi-distribution.jar").exists():
        raise OntologyError(
            f"the OWL API is not installed (no owlapi-distribution.jar in {OWLAPI_JAR_DIR}); "
            "install Debian's libowlapi-java (make system-deps)"
        )
    jars = sorted(
        str(p)
        for p in OWLAPI_JAR_DIR.glob("*.jar")
        if not _EXCLUDED_JARS.search(p.name) and not p.is_symlink()
    )
    return ":".join(jars)


def _compiled_tool() -> Path:
    """Compile the Java tool once per source version into the user's cache."""
    source = files("reasoner").joinpath("java", _JAVA_SOURCE).read_bytes()
    digest = hashlib.sha256(source).hexdigest()[:12]
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "fitmeasure"
    out = cache / f"owlapi-{digest}"
    if (out / "OntologyTool.class").exists():
        return out
    if shutil.which("javac") is None:
        raise OntologyError("javac is needed to build the OWL API check (install a JDK)")
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / _JAVA_SOURCE
        src.write_bytes(source)
        build = Path(tmp) / "classes"
        build.mkdir()
        proc = subprocess.run(
            ["javac", "-nowarn", "-cp", _classpath(), "-d", str(build), str(src)],
            capture_output=True,
            text=True,
            check=False,
        )
        if proc.returncode != 0:
            raise OntologyError(f"cannot compile the OWL API tool: {proc.stderr.strip()}")
        out.parent.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(out, ignore_errors=True)
        shutil.copytree(build, out)
    return out


def _run_tool(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    classes = _compiled_tool()
    return subprocess.run(
        ["java", "-cp", f"{classes}:{_classpath()}", "OntologyTool", *args],
        capture_output=True,
        text=True,
        check=False,
        timeout=timeout,
    )


def dl_profile(path: Path) -> ProfileReport:
    """Check ``path`` against the OWL 2 DL profile with the OWL API."""
    proc = _run_tool("profile", str(path))
    if proc.returncode not in (0, 1):
        raise OntologyError(f"the OWL API cannot load {path}", [proc.stderr.strip()[-2000:]])
    violations, counts = [], {}
    for line in proc.stdout.splitlines():
        key, _, value = line.partition(": ")
        if key == "violation":
            violations.append(value)
        elif value.isdigit():
            counts[key] = int(value)
    return ProfileReport(violations, counts)


def resave_with_owlapi(path: Path, out: Path) -> None:
    """Load ``path`` and save it as Turtle to ``out`` through the OWL API (as Protégé does)."""
    proc = _run_tool("resave", str(path), str(out))
    if proc.returncode != 0:
        raise OntologyError(f"the OWL API cannot re-save {path}", [proc.stderr.strip()[-2000:]])


def to_ntriples(path: Path) -> bytes:
    """The ontology at ``path`` (any supported syntax) as N-Triples."""
    store = ox.Store()
    fmt = SUFFIX_FORMATS.get(path.suffix.lower(), ox.RdfFormat.TURTLE)
    try:
        store.load(path.read_bytes(), format=fmt)
    except (SyntaxError, ValueError, OSError) as exc:
        raise OntologyError(f"{path} does not parse: {exc}") from exc
    data = store.dump(format=ox.RdfFormat.N_TRIPLES, from_graph=ox.DefaultGraph())
    assert data is not None
    return data


def hermit(path: Path) -> ReasonerReport:
    """Run HermiT (owlready2) on ``path``: consistency and unsatisfiable named classes."""
    import owlready2  # a heavy import, only for this check

    nt = to_ntriples(path)
    with tempfile.TemporaryDirectory() as tmp:
        nt_path = Path(tmp) / "ontology.nt"
        nt_path.write_bytes(nt)
        world = owlready2.World()
        onto = world.get_ontology(nt_path.as_uri()).load(format="ntriples")
        try:
            with onto:
                owlready2.sync_reasoner_hermit(world, infer_property_values=False, debug=0)
        except owlready2.OwlReadyInconsistentOntologyError as exc:
            return ReasonerReport(False, [], str(exc))
        unsat = sorted(
            c.iri
            for c in world.inconsistent_classes()
            if c.iri != "http://www.w3.org/2002/07/owl#Nothing"
        )
        world.close()
    return ReasonerReport(True, unsat)


def catalogue_mismatches(kb: KnowledgeBase, entries: list[CatalogueEntry]) -> list[str]:
    """Where the knowledge base and a catalogue disagree about classes or admissible values."""
    problems = []
    expected = {e.label: e for e in entries}
    for label in sorted(set(expected) - set(kb.classes)):
        problems.append(f"{label}: in the catalogue, not in the ontology")
    for label in sorted(set(kb.classes) - set(expected)):
        problems.append(f"{label}: in the ontology, not in the catalogue")
    for label in sorted(set(expected) & set(kb.classes)):
        entry, cls = expected[label], kb.classes[label]
        wanted = {
            Feature.AREA: {a.value for a in entry.areas},
            Feature.THICKNESS: {t.value for t in entry.thicknesses},
            Feature.FLAT: {code_of(Feature.FLAT, f) for f in entry.flats},
            Feature.ASPECT_RATIO: {r.value for r in entry.aspect_ratios},
        }
        for feature, codes in wanted.items():
            got = set(cls.admissible_codes(feature))
            if got != codes:
                problems.append(
                    f"{label}: {feature.value} admits {'|'.join(sorted(got)) or 'nothing'} "
                    f"in the ontology, {'|'.join(sorted(codes))} in the catalogue"
                )
        if entry.index != cls.index:
            problems.append(
                f"{label}: index {cls.index} in the ontology, {entry.index} in the catalogue"
            )
    return problems


def dropped_classes(current: KnowledgeBase, new: KnowledgeBase) -> list[str]:
    """Classes (with features) of ``current`` that ``new`` lacks or describes with none."""
    problems = []
    for label, cls in current.classes.items():
        if not cls.admissible:
            continue
        other = new.classes.get(label)
        if other is None:
            problems.append(f"class {label} was dropped")
            continue
        lost = sorted(f.value for f in cls.admissible if f not in other.admissible)
        if lost:
            problems.append(f"class {label} lost its {', '.join(lost)}")
    return problems


def validate_replacement(
    data: bytes, fmt: ox.RdfFormat, current: KnowledgeBase, reasoner: bool = True
) -> KnowledgeBase:
    """A new knowledge base from ``data``, or :class:`OntologyError` with every problem found.

    Checks: it parses and describes the size vocabulary; the OWL API's OWL 2 DL profile;
    HermiT consistency and satisfiability; no class of ``current`` is dropped with its features.
    """
    new = KnowledgeBase.from_bytes(data, fmt, source="<upload>")
    problems = dropped_classes(current, new)
    if reasoner:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "upload.nt"
            path.write_bytes(
                new.store.dump(format=ox.RdfFormat.N_TRIPLES, from_graph=ox.DefaultGraph()) or b""
            )
            report = dl_profile(path)
            problems += [f"OWL 2 DL: {v}" for v in report.violations]
            verdict = hermit(path)
            if not verdict.consistent:
                problems.append(f"HermiT: the ontology is inconsistent: {verdict.message}")
            problems += [f"HermiT: unsatisfiable class {c}" for c in verdict.unsatisfiable]
    if problems:
        raise OntologyError("the ontology was rejected; the previous one keeps serving", problems)
    return new
