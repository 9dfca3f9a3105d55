"""Programmatic edits of a size ontology (what `fitmeasure tune --write-ontology` writes)."""

from __future__ import annotations

from decimal import Decimal

import rdflib
from rdflib.namespace import RDF

FM = rdflib.Namespace("https://w3id.org/fit-to-measure/size#")
_BOUNDS = (FM.minInclusive, FM.minExclusive, FM.maxInclusive, FM.maxExclusive)


def scale_area_thresholds(turtle: str, factor: float) -> str:
    """Multiply every front-area bin bound by ``factor``; returns Turtle."""
    g = rdflib.Graph()
    g.parse(data=turtle, format="turtle")
    for value in list(g.subjects(RDF.type, FM.FrontArea)):
        for prop in _BOUNDS:
            for lit in list(g.objects(value, prop)):
                scaled = (Decimal(str(lit)) * Decimal(str(factor))).quantize(Decimal("0.000001"))
                g.set((value, prop, rdflib.Literal(scaled.normalize())))
    return g.serialize(format="turtle")
