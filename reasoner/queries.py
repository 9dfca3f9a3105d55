"""The SPARQL the knowledge base asks, as named constants.

Values from requests never enter query text: they are bound through pyoxigraph's
``substitutions`` (RDF-dev SEP-0007), which requires the bound variables to be projected.
List membership goes through ``rdf:rest*/rdf:first``, so the order in which Protégé writes
an ``owl:oneOf`` or ``owl:unionOf`` list never matters.
"""

from __future__ import annotations

from reasoner.qualities import Feature

PREFIXES = """\
PREFIX fm:   <https://w3id.org/fit-to-measure/size#>
PREFIX owl:  <http://www.w3.org/2002/07/owl#>
PREFIX rdf:  <http://www.w3.org/1999/02/22-rdf-syntax-ns#>
PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>
PREFIX skos: <http://www.w3.org/2004/02/skos/core#>
PREFIX xsd:  <http://www.w3.org/2001/XMLSchema#>
"""

#: Every qualitative value with its partition, code, order, bounds and unit.
QUALITATIVE_VALUES = (
    PREFIXES
    + """
SELECT ?partition ?value ?notation ?ordinal ?minInclusive ?minExclusive ?maxInclusive
       ?maxExclusive ?unit ?label ?comment
WHERE {
  VALUES ?partition { fm:FrontArea fm:Thickness fm:Flatness fm:AspectRatio }
  ?value a ?partition ; skos:notation ?notation .
  OPTIONAL { ?value fm:ordinal ?ordinal }
  OPTIONAL { ?value fm:minInclusive ?minInclusive }
  OPTIONAL { ?value fm:minExclusive ?minExclusive }
  OPTIONAL { ?value fm:maxInclusive ?maxInclusive }
  OPTIONAL { ?value fm:maxExclusive ?maxExclusive }
  OPTIONAL { ?partition fm:unit ?unit }
  OPTIONAL { ?value rdfs:label ?label }
  OPTIONAL { ?value rdfs:comment ?comment }
}
"""
)

#: The classes of the domain: every named subclass of fm:PhysicalObject with a label.
CLASSES = (
    PREFIXES
    + """
SELECT ?cls ?label ?name ?index ?minExtent ?maxExtent
WHERE {
  ?cls rdfs:subClassOf+ fm:PhysicalObject ; skos:notation ?label .
  FILTER(isIRI(?cls))
  OPTIONAL { ?cls rdfs:label ?name }
  OPTIONAL { ?cls fm:classIndex ?index }
  OPTIONAL { ?cls fm:measuredMinExtent ?minExtent }
  OPTIONAL { ?cls fm:measuredMaxExtent ?maxExtent }
}
"""
)

#: Each universal restriction a class (or a superclass) places on a size property, with the
#: members of its enumeration. Several restrictions on one property intersect.
ADMISSIBLE_VALUES = (
    PREFIXES
    + """
SELECT ?label ?property ?restriction ?notation
WHERE {
  ?cls rdfs:subClassOf+ fm:PhysicalObject ; skos:notation ?label .
  FILTER(isIRI(?cls))
  ?cls rdfs:subClassOf* ?super .
  ?super rdfs:subClassOf ?restriction .
  ?restriction owl:onProperty ?property ; owl:allValuesFrom ?range .
  VALUES ?property { fm:hasFrontArea fm:hasThickness fm:hasFlatness fm:hasAspectRatio }
  OPTIONAL {
    ?range (owl:unionOf/rdf:rest*/rdf:first)?/owl:oneOf/rdf:rest*/rdf:first ?member .
    ?member skos:notation ?notation .
  }
}
"""
)

#: The size property that carries each feature.
FEATURE_PROPERTY = {
    Feature.AREA: "fm:hasFrontArea",
    Feature.THICKNESS: "fm:hasThickness",
    Feature.FLAT: "fm:hasFlatness",
    Feature.ASPECT_RATIO: "fm:hasAspectRatio",
}

#: The variable that receives the observed value of each feature (an individual's IRI).
FEATURE_VARIABLE = {
    Feature.AREA: "area",
    Feature.THICKNESS: "thickness",
    Feature.FLAT: "flatness",
    Feature.ASPECT_RATIO: "aspectRatio",
}

_PLAUSIBLE_HEAD = """
SELECT ?label {projection}
WHERE {{
  ?cls rdfs:subClassOf+ fm:PhysicalObject ; skos:notation ?label .
  FILTER(isIRI(?cls))
"""

# A class is ruled out for a feature when some restriction on the feature's property
# does not list the observed value. MINUS, not FILTER NOT EXISTS: oxigraph evaluates the
# MINUS operands once and joins (1-2 ms over the KMi ontology), where the correlated
# NOT EXISTS form costs a few hundred milliseconds.
_PLAUSIBLE_BLOCK = """
  MINUS {{
    ?cls rdfs:subClassOf* ?sup_{var} .
    ?sup_{var} rdfs:subClassOf ?r_{var} .
    ?r_{var} owl:onProperty {prop} ; owl:allValuesFrom ?range_{var} .
    MINUS {{
      ?range_{var} (owl:unionOf/rdf:rest*/rdf:first)?/owl:oneOf/rdf:rest*/rdf:first ?{var}
    }}
  }}
"""


def plausible_query(features: tuple[Feature, ...]) -> str:
    """The query for classes that admit one observed value per feature in ``features``.

    Bind each feature's variable (:data:`FEATURE_VARIABLE`) to the IRI of the observed value
    with ``substitutions``; an empty tuple selects every class.
    """
    ordered = [f for f in Feature if f in features]
    projection = " ".join(f"?{FEATURE_VARIABLE[f]}" for f in ordered)
    text = PREFIXES + _PLAUSIBLE_HEAD.format(projection=projection)
    for feature in ordered:
        text += _PLAUSIBLE_BLOCK.format(
            var=FEATURE_VARIABLE[feature], prop=FEATURE_PROPERTY[feature]
        )
    return text + "}\n"
