"""Turn a size catalogue into an OWL 2 DL ontology in Turtle, written for people to read.

The output is the size vocabulary (``ontology/vocabulary.ttl``: value partitions with their
thresholds) followed by one OWL class per catalogue entry. A class states what it admits
with universal restrictions over enumerations, for example::

    kmi:FireExtinguisher rdfs:subClassOf [ a owl:Restriction ;
        owl:onProperty fm:hasFrontArea ;
        owl:allValuesFrom [ a owl:Class ; owl:oneOf ( fm:AreaMedium ) ] ] .

i.e. "every front area of a fire extinguisher is medium". Several admissible values are
several members of the enumeration; queries never depend on their order.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import date

from ontology import VOCABULARY
from reasoner.catalogue import CatalogueEntry
from reasoner.qualities import Area, AspectRatio, Thickness

FM = "https://w3id.org/fit-to-measure/size#"

AREA_IRI = {
    Area.XS: "fm:AreaXS",
    Area.SMALL: "fm:AreaSmall",
    Area.MEDIUM: "fm:AreaMedium",
    Area.LARGE: "fm:AreaLarge",
    Area.XL: "fm:AreaXL",
}
THICKNESS_IRI = {
    Thickness.FLAT: "fm:ThicknessFlat",
    Thickness.THIN: "fm:ThicknessThin",
    Thickness.THICK: "fm:ThicknessThick",
    Thickness.BULKY: "fm:ThicknessBulky",
}
FLAT_IRI = {True: "fm:Flat", False: "fm:NonFlat"}
AR_IRI = {
    AspectRatio.TTW: "fm:TallerThanWide",
    AspectRatio.EQ: "fm:Equivalent",
    AspectRatio.WTT: "fm:WiderThanTall",
}


@dataclass(frozen=True)
class OntologyMetadata:
    """What the ontology header says about itself and its data."""

    iri: str
    prefix: str
    title: str
    version: str
    source: str
    license: str
    citation: str
    description: str


KMI_METADATA = OntologyMetadata(
    iri="https://w3id.org/fit-to-measure/kmi",
    prefix="kmi",
    title="KMi object sizes",
    version="1.0.0",
    source="https://github.com/kmi-robots/object_reasoner (data/KMi_obj_catalogue.json, "
    "KMi_obj_catalogue_manual.csv, class_to_index.json)",
    license="https://www.apache.org/licenses/LICENSE-2.0",
    citation="A. Chiatti, E. Motta, E. Daga, G. Bardaro. Fit to Measure: Reasoning about "
    "Sizes for Robust Object Recognition. AAAI-MAKE 2021.",
    description="Typical qualitative sizes of the 60 object classes that the KMi service "
    "robot HanS recognises: admissible front area, thickness, flatness and aspect ratio per "
    "class, with the measured extents of real instances where the authors recorded them.",
)


def class_local_name(label: str) -> str:
    """``fire_extinguisher`` -> ``FireExtinguisher`` (a valid Turtle local name)."""
    parts = re.split(r"[^0-9A-Za-z]+", label)
    name = "".join(p[:1].upper() + p[1:] for p in parts if p)
    if not name or not name[0].isalpha():
        name = "C" + name
    return name


def _literal(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'"{escaped}"'


def _restriction(prop: str, members: Iterable[str]) -> str:
    listed = " ".join(sorted(members))
    return (
        f"[ a owl:Restriction ; owl:onProperty {prop} ;\n"
        f"          owl:allValuesFrom [ a owl:Class ; owl:oneOf ( {listed} ) ] ]"
    )


def _extent(values: tuple[float, ...]) -> str:
    return _literal(" ".join(f"{v:g}" for v in values))


def _class_block(entry: CatalogueEntry, prefix: str) -> str:
    name = f"{prefix}:{class_local_name(entry.label)}"
    readable = entry.label.replace("_", " ")
    restrictions = [
        _restriction("fm:hasFrontArea", (AREA_IRI[a] for a in entry.areas)),
        _restriction("fm:hasThickness", (THICKNESS_IRI[t] for t in entry.thicknesses)),
        _restriction("fm:hasFlatness", (FLAT_IRI[f] for f in entry.flats)),
        _restriction("fm:hasAspectRatio", (AR_IRI[r] for r in entry.aspect_ratios)),
    ]
    lines = [
        f"{name} a owl:Class ;",
        f"    rdfs:label {_literal(readable)}@en ;",
        f"    skos:notation {_literal(entry.label)} ;",
        f"    fm:classIndex {entry.index} ;",
    ]
    if entry.min_extent_m is not None:
        lines.append(f"    fm:measuredMinExtent {_extent(entry.min_extent_m)} ;")
    if entry.max_extent_m is not None:
        lines.append(f"    fm:measuredMaxExtent {_extent(entry.max_extent_m)} ;")
    lines.extend(f"    rdfs:comment {_literal(fix)}@en ;" for fix in entry.fixes)
    lines.append("    rdfs:subClassOf fm:PhysicalObject ,")
    lines.append("        " + " ,\n        ".join(restrictions) + " .")
    return "\n".join(lines)


def build_turtle(entries: list[CatalogueEntry], meta: OntologyMetadata = KMI_METADATA) -> str:
    """The complete ontology for ``entries`` as Turtle text."""
    vocab = VOCABULARY.read_text()
    prefix_lines = [ln for ln in vocab.splitlines() if ln.startswith("@prefix")]
    body = "\n".join(ln for ln in vocab.splitlines() if not ln.startswith("@prefix"))
    body = "\n".join(ln for ln in body.splitlines() if not ln.startswith("# This file is the"))
    header = [
        *prefix_lines,
        f"@prefix {meta.prefix}: <{meta.iri}#> .",
        "",
        f"<{meta.iri}> a owl:Ontology ;",
        f"    owl:versionIRI <{meta.iri}/{meta.version}> ;",
        f"    owl:versionInfo {_literal(meta.version)} ;",
        f"    dcterms:title {_literal(meta.title)}@en ;",
        f"    dcterms:description {_literal(meta.description)}@en ;",
        f"    dcterms:source {_literal(meta.source)} ;",
        f"    dcterms:license <{meta.license}> ;",
        f"    dcterms:bibliographicCitation {_literal(meta.citation)} ;",
        f"    dcterms:created {_literal(date.today().isoformat())} ;",
        f"    rdfs:comment {_literal(_EDIT_NOTE)}@en .",
        "",
    ]
    classes = [
        "",
        "# ---------------------------------------------------------------- classes",
        "",
    ]
    for entry in entries:
        classes.append(_class_block(entry, meta.prefix))
        classes.append("")
    return "\n".join(header) + body.rstrip() + "\n" + "\n".join(classes)


_EDIT_NOTE = (
    "Generated by `fitmeasure ontology build` and meant to be edited in Protégé. A class "
    "admits the qualitative values listed in the owl:oneOf of its universal restrictions "
    "(the order of the list does not matter). The bounds of the bins (fm:minInclusive, ...) "
    "are the quantisation thresholds the service uses."
)
