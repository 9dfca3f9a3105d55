"""The size knowledge base: an ontology loaded into pyoxigraph and the answers it gives.

Everything the reasoner needs per detection is computed once per loaded ontology with
SPARQL (:mod:`reasoner.queries`), so that a lookup is a dictionary access and a set
intersection (microseconds) instead of a query.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import pyoxigraph as ox

from reasoner import queries
from reasoner.errors import OntologyError
from reasoner.qualities import (
    FLATNESS_NOTATION,
    Area,
    AspectRatio,
    Feature,
    Thickness,
)
from reasoner.quantise import Bin, Thresholds

FM = "https://w3id.org/fit-to-measure/size#"

_PARTITION_FEATURE = {
    FM + "FrontArea": Feature.AREA,
    FM + "Thickness": Feature.THICKNESS,
    FM + "Flatness": Feature.FLAT,
    FM + "AspectRatio": Feature.ASPECT_RATIO,
}
_PROPERTY_FEATURE = {FM + p.split(":")[1]: f for f, p in queries.FEATURE_PROPERTY.items()}

#: The codes the API speaks for each feature, as they appear in ``skos:notation``.
FEATURE_CODES: dict[Feature, tuple[str, ...]] = {
    Feature.AREA: tuple(a.value for a in Area),
    Feature.THICKNESS: tuple(t.value for t in Thickness),
    Feature.FLAT: (FLATNESS_NOTATION[True], FLATNESS_NOTATION[False]),
    Feature.ASPECT_RATIO: tuple(r.value for r in AspectRatio),
}

SUFFIX_FORMATS = {
    ".ttl": ox.RdfFormat.TURTLE,
    ".nt": ox.RdfFormat.N_TRIPLES,
    ".owl": ox.RdfFormat.RDF_XML,
    ".rdf": ox.RdfFormat.RDF_XML,
    ".xml": ox.RdfFormat.RDF_XML,
    ".jsonld": ox.RdfFormat.JSON_LD,
}


def code_of(feature: Feature, value: str | bool) -> str:
    """The ``skos:notation`` for an API value (flatness is a bool in the API)."""
    if feature is Feature.FLAT:
        if not isinstance(value, bool):
            raise TypeError("flatness is a bool")
        return FLATNESS_NOTATION[value]
    return str(value)


@dataclass(frozen=True)
class KBClass:
    """One object class with what it admits (codes per feature) and its measured extents."""

    label: str
    iri: str
    name: str
    index: int | None
    admissible: dict[Feature, frozenset[str]]
    min_extent_m: tuple[float, ...] | None = None
    max_extent_m: tuple[float, ...] | None = None

    def admits(self, feature: Feature, code: str) -> bool:
        allowed = self.admissible.get(feature)
        return allowed is None or code in allowed

    def admissible_codes(self, feature: Feature) -> tuple[str, ...]:
        """Admitted codes in the feature's order (every code when the class says nothing)."""
        allowed = self.admissible.get(feature)
        return tuple(c for c in FEATURE_CODES[feature] if allowed is None or c in allowed)


def _extents(term: ox.Literal | None) -> tuple[float, ...] | None:
    if term is None:
        return None
    try:
        return tuple(float(v) for v in term.value.split())
    except ValueError:
        return None


@dataclass
class KnowledgeBase:
    """A loaded size ontology: store, thresholds, classes and precomputed plausibility."""

    store: ox.Store
    thresholds: Thresholds
    classes: dict[str, KBClass]
    value_iri: dict[tuple[Feature, str], ox.NamedNode]
    source: str = "<memory>"
    _admitting: dict[tuple[Feature, str], frozenset[str]] = field(default_factory=dict)

    # ------------------------------------------------------------------ loading

    @classmethod
    def from_path(cls, path: Path) -> KnowledgeBase:
        fmt = SUFFIX_FORMATS.get(path.suffix.lower(), ox.RdfFormat.TURTLE)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise OntologyError(f"cannot read ontology {path}: {exc}") from exc
        return cls.from_bytes(data, fmt, source=str(path))

    @classmethod
    def from_bytes(
        cls, data: bytes, fmt: ox.RdfFormat = ox.RdfFormat.TURTLE, source: str = "<memory>"
    ) -> KnowledgeBase:
        store = ox.Store()
        try:
            store.load(data, format=fmt)
        except (SyntaxError, ValueError, OSError) as exc:
            raise OntologyError(f"{source} does not parse as {fmt.name}: {exc}") from exc
        return cls.from_store(store, source=source)

    @classmethod
    def from_store(cls, store: ox.Store, source: str = "<memory>") -> KnowledgeBase:
        thresholds, value_iri = _read_values(store)
        classes = _read_classes(store)
        if not classes:
            raise OntologyError(
                "the ontology defines no class: expected named subclasses of fm:PhysicalObject "
                "with a skos:notation"
            )
        kb = cls(store, thresholds, classes, value_iri, source)
        kb._admitting = kb._precompute()
        return kb

    def _precompute(self) -> dict[tuple[Feature, str], frozenset[str]]:
        """For every feature value, the classes that admit it: one SPARQL query each."""
        table = {}
        for feature, codes in FEATURE_CODES.items():
            for code in codes:
                table[(feature, code)] = frozenset(self.sparql_plausible({feature: code}))
        return table

    # ------------------------------------------------------------------ answers

    @property
    def labels(self) -> list[str]:
        """Class labels ordered by class index, then label."""
        return sorted(self.classes, key=lambda k: (self.classes[k].index or 0, k))

    def sparql_plausible(self, observed: dict[Feature, str]) -> list[str]:
        """Classes that admit every observed code, answered by SPARQL (not cached)."""
        subs: dict[ox.Variable, ox.NamedNode | ox.BlankNode | ox.Literal | ox.Triple] = {}
        for feature, code in observed.items():
            iri = self.value_iri.get((feature, code))
            if iri is None:
                raise OntologyError(f"the ontology has no {feature.value} value {code!r}")
            subs[ox.Variable(queries.FEATURE_VARIABLE[feature])] = iri
        query = queries.plausible_query(tuple(observed))
        found = {sol["label"].value for sol in self.store.query(query, substitutions=subs)}  # type: ignore[union-attr]
        return [label for label in self.labels if label in found]

    def plausible(self, observed: dict[Feature, str]) -> list[str]:
        """Classes that admit every observed code (precomputed; ordered by class index)."""
        allowed = self.plausible_set(observed)
        return [label for label in self.labels if label in allowed]

    def plausible_set(self, observed: dict[Feature, str]) -> frozenset[str]:
        """As :meth:`plausible`, unordered: the hot path of validation."""
        allowed: frozenset[str] = frozenset(self.classes)
        for feature, code in observed.items():
            try:
                allowed = allowed & self._admitting[(feature, code)]
            except KeyError:
                raise OntologyError(f"no {feature.value} value {code!r}") from None
        return allowed


def _num(term: ox.Literal | None) -> float | None:
    return None if term is None else float(term.value)


def _read_values(store: ox.Store) -> tuple[Thresholds, dict[tuple[Feature, str], ox.NamedNode]]:
    bins: dict[Feature, list[Bin]] = defaultdict(list)
    value_iri: dict[tuple[Feature, str], ox.NamedNode] = {}
    ar: dict[str, float] = {}
    problems = []
    for sol in store.query(queries.QUALITATIVE_VALUES):  # type: ignore[union-attr]
        feature = _PARTITION_FEATURE[sol["partition"].value]
        code = sol["notation"].value
        if code not in FEATURE_CODES[feature]:
            problems.append(f"{feature.value}: unknown code {code!r} on {sol['value'].value}")
            continue
        value_iri[(feature, code)] = sol["value"]
        lo_i, lo_e = _num(sol["minInclusive"]), _num(sol["minExclusive"])
        hi_i, hi_e = _num(sol["maxInclusive"]), _num(sol["maxExclusive"])
        if (lo_i is not None and lo_e is not None) or (hi_i is not None and hi_e is not None):
            problems.append(f"{code}: a bin has both an inclusive and an exclusive bound")
        if feature is Feature.ASPECT_RATIO:
            if lo_i is not None:
                ar[code] = lo_i
            continue
        ordinal = int(sol["ordinal"].value) if sol["ordinal"] is not None else 0
        bins[feature].append(
            Bin(
                code,
                ordinal,
                lower=lo_i if lo_i is not None else lo_e,
                lower_inclusive=lo_e is None,
                upper=hi_i if hi_i is not None else hi_e,
                upper_inclusive=hi_i is not None,
            )
        )
    for feature, codes in FEATURE_CODES.items():
        missing = [c for c in codes if (feature, c) not in value_iri]
        if missing:
            problems.append(f"{feature.value}: the ontology lacks the values {', '.join(missing)}")
    for code in (AspectRatio.TTW.value, AspectRatio.WTT.value):
        if code not in ar:
            problems.append(f"aspect ratio {code}: no fm:minInclusive ratio (the cutoff ω)")
    if problems:
        raise OntologyError("the ontology's size vocabulary is incomplete", problems)

    def ordered(f: Feature) -> tuple[Bin, ...]:
        return tuple(sorted(bins[f], key=lambda b: b.ordinal))

    th = Thresholds(
        area=ordered(Feature.AREA),
        thickness=ordered(Feature.THICKNESS),
        flatness=ordered(Feature.FLAT),
        ttw_min_ratio=ar[AspectRatio.TTW.value],
        wtt_min_ratio=ar[AspectRatio.WTT.value],
    )
    return th, value_iri


def _read_classes(store: ox.Store) -> dict[str, KBClass]:
    rows: dict[str, dict[str, object]] = {}
    for sol in store.query(queries.CLASSES):  # type: ignore[union-attr]
        label = sol["label"].value
        if label in rows and rows[label]["iri"] != sol["cls"].value:
            raise OntologyError(
                f"two classes share the label {label!r}: "
                f"{rows[label]['iri']} and {sol['cls'].value}"
            )
        index = sol["index"]
        rows[label] = {
            "iri": sol["cls"].value,
            "name": sol["name"].value if sol["name"] is not None else label.replace("_", " "),
            "index": int(index.value) if index is not None else None,
            "min": _extents(sol["minExtent"]),
            "max": _extents(sol["maxExtent"]),
        }
    # restriction node -> admitted codes; several restrictions on one property intersect
    per_restriction: dict[tuple[str, Feature, str], set[str]] = defaultdict(set)
    for sol in store.query(queries.ADMISSIBLE_VALUES):  # type: ignore[union-attr]
        key = (
            sol["label"].value,
            _PROPERTY_FEATURE[sol["property"].value],
            str(sol["restriction"]),
        )
        per_restriction[key]
        if sol["notation"] is not None:
            per_restriction[key].add(sol["notation"].value)
    admissible: dict[str, dict[Feature, frozenset[str]]] = defaultdict(dict)
    for (label, feature, _), codes in per_restriction.items():
        current = admissible[label].get(feature)
        admissible[label][feature] = frozenset(codes) if current is None else current & codes
    return {
        label: KBClass(
            label=label,
            iri=str(row["iri"]),
            name=str(row["name"]),
            index=row["index"],  # type: ignore[arg-type]
            admissible=admissible.get(label, {}),
            min_extent_m=row["min"],  # type: ignore[arg-type]
            max_extent_m=row["max"],  # type: ignore[arg-type]
        )
        for label, row in rows.items()
    }
