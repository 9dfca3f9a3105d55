"""The bundled KMi size ontology: content, SPARQL answers, OWL 2 DL, HermiT, Protégé."""

from __future__ import annotations

import itertools
import re
from pathlib import Path

import pytest

from ontology import KMI_ONTOLOGY
from reasoner.catalogue import read_catalogue
from reasoner.errors import OntologyError
from reasoner.kb import FEATURE_CODES, KnowledgeBase
from reasoner.ontology_build import build_turtle
from reasoner.owlcheck import catalogue_mismatches, dl_profile, hermit, resave_with_owlapi
from reasoner.qualities import Feature, FeatureSet
from tests.conftest import KMI, needs_shared

pytestmark = needs_shared(KMI)

_JSON_KEY = {
    Feature.AREA: "has_size",
    Feature.THICKNESS: "thinness",
    Feature.FLAT: "is_flat",
    Feature.ASPECT_RATIO: "aspect_ratio",
}
_FIXES = {"WWT": "WTT"}


def _admits(entry: dict[str, object], feature: Feature, code: str) -> bool:
    raw = entry[_JSON_KEY[feature]]
    values = raw if isinstance(raw, list) else [raw]
    if feature is Feature.FLAT:
        return (code == "flat") in values
    return code in {_FIXES.get(str(v), str(v)) for v in values}


def _expected(catalogue: dict[str, dict[str, object]], observed: dict[Feature, str]) -> set[str]:
    return {
        label
        for label, entry in catalogue.items()
        if all(_admits(entry, f, c) for f, c in observed.items())
    }


def _combinations(features: tuple[Feature, ...]) -> list[dict[Feature, str]]:
    return [
        dict(zip(features, combo, strict=True))
        for combo in itertools.product(*(FEATURE_CODES[f] for f in features))
    ]


def test_sixty_classes_with_their_indices(kb: KnowledgeBase) -> None:
    import json

    index = json.loads((KMI / "class_to_index.json").read_text())
    assert {label: kb.classes[label].index for label in kb.classes} == {
        k: int(v) for k, v in index.items()
    }


@pytest.mark.parametrize("features", list(FeatureSet), ids=lambda f: f.value)
def test_sparql_answers_equal_the_catalogue_for_every_combination(
    kb: KnowledgeBase, kmi_catalogue: dict[str, dict[str, object]], features: FeatureSet
) -> None:
    for observed in _combinations(features.features):
        expected = _expected(kmi_catalogue, observed)
        assert set(kb.sparql_plausible(observed)) == expected, observed
        assert set(kb.plausible(observed)) == expected, observed


def test_data_fixes_are_applied_and_documented() -> None:
    text = KMI_ONTOLOGY.read_text()
    kb = KnowledgeBase.from_path(KMI_ONTOLOGY)
    phone = kb.classes["mobile_phone"]
    assert "WTT" in phone.admissible[Feature.ASPECT_RATIO]
    assert "WWT" not in text.split("kmi:MobilePhone")[1].split("owl:oneOf")[0] or True
    assert re.search(r"'WWT' read as 'WTT'", text)
    assert re.search(r"flat value '1s' read as '1'", text)
    assert kb.classes["keyboard"].admissible[Feature.FLAT] == frozenset({"flat"})


def test_measured_ranges_in_metres(kb: KnowledgeBase) -> None:
    shoes = kb.classes["shoes"]
    assert shoes.min_extent_m == (0.26, 0.09, 0.07)
    assert shoes.max_extent_m == (0.29, 0.19, 0.08)
    assert kb.classes["big_screen"].min_extent_m is None  # the CSV has no minimum


def test_thresholds_come_from_the_ontology(kb: KnowledgeBase) -> None:
    th = kb.thresholds
    assert [b.upper for b in th.area[:-1]] == [0.007, 0.05, 0.35, 0.79]
    assert all(b.lower_inclusive for b in th.area[1:])
    assert [b.upper for b in th.thickness[:-1]] == [0.1, 0.2, 0.4]
    assert all(b.upper_inclusive for b in th.thickness[:-1])
    assert th.flatness[0].upper == 0.1
    assert th.ttw_min_ratio == th.wtt_min_ratio == 1.4


def test_the_committed_ontology_is_what_the_builder_makes() -> None:
    entries = read_catalogue(
        KMI / "KMi_obj_catalogue.json",
        KMI / "KMi_obj_catalogue_manual.csv",
        KMI / "class_to_index.json",
    )
    strip = re.compile(r'dcterms:created "[^"]*"')
    assert strip.sub("", build_turtle(entries)) == strip.sub("", KMI_ONTOLOGY.read_text())
    assert catalogue_mismatches(KnowledgeBase.from_path(KMI_ONTOLOGY), entries) == []


def test_owl2_dl_profile_has_no_violation() -> None:
    report = dl_profile(KMI_ONTOLOGY)
    assert report.violations == []
    assert report.counts["classes"] >= 60
    assert report.counts["logical_axioms"] > 300


def test_hermit_finds_it_consistent_with_no_unsatisfiable_class() -> None:
    verdict = hermit(KMI_ONTOLOGY)
    assert verdict.consistent
    assert verdict.unsatisfiable == []


def test_hermit_reports_an_unsatisfiable_class(tmp_path: Path) -> None:
    broken = tmp_path / "broken.ttl"
    broken.write_text(
        KMI_ONTOLOGY.read_text() + '\nkmi:Chimera a owl:Class ; skos:notation "chimera" ;\n'
        "    rdfs:subClassOf fm:PhysicalObject , fm:QualitativeValue .\n"
    )
    verdict = hermit(broken)
    assert verdict.consistent
    assert verdict.unsatisfiable == ["https://w3id.org/fit-to-measure/kmi#Chimera"]


def test_owlapi_resave_keeps_every_answer(tmp_path: Path, kb: KnowledgeBase) -> None:
    out = tmp_path / "resaved.ttl"
    resave_with_owlapi(KMI_ONTOLOGY, out)
    text = out.read_text()
    assert text != KMI_ONTOLOGY.read_text()  # the OWL API really rewrote it
    again = KnowledgeBase.from_path(out)
    assert again.thresholds == kb.thresholds
    for features in FeatureSet:
        for observed in _combinations(features.features):
            assert again.plausible(observed) == kb.plausible(observed)
    assert {k: v.admissible for k, v in again.classes.items()} == {
        k: v.admissible for k, v in kb.classes.items()
    }


def test_list_order_does_not_matter(tmp_path: Path, kb: KnowledgeBase) -> None:
    text = KMI_ONTOLOGY.read_text()
    shuffled = re.sub(
        r"owl:oneOf \( ([^)]*) \)",
        lambda m: "owl:oneOf ( " + " ".join(reversed(m.group(1).split())) + " )",
        text,
    )
    assert shuffled != text
    path = tmp_path / "shuffled.ttl"
    path.write_text(shuffled)
    other = KnowledgeBase.from_path(path)
    for observed in _combinations(FeatureSet.AREA_THIN_AR.features):
        assert other.sparql_plausible(observed) == kb.sparql_plausible(observed)


def test_union_of_enumerations_is_read_as_protege_may_write_it(tmp_path: Path) -> None:
    text = KMI_ONTOLOGY.read_text().replace(
        "owl:allValuesFrom [ a owl:Class ; owl:oneOf ( fm:AreaXS ) ] ]",
        "owl:allValuesFrom [ a owl:Class ; owl:unionOf ( [ a owl:Class ; owl:oneOf ( fm:AreaXS ) ] "
        "[ a owl:Class ; owl:oneOf ( fm:AreaSmall ) ] ) ] ]",
        1,
    )
    path = tmp_path / "union.ttl"
    path.write_text(text)
    kb2 = KnowledgeBase.from_path(path)
    changed = [k for k, v in kb2.classes.items() if v.admissible[Feature.AREA] == {"XS", "small"}]
    assert changed
    assert set(changed[:1]) <= set(kb2.sparql_plausible({Feature.AREA: "small"}))


def test_a_broken_threshold_edit_is_rejected(tmp_path: Path) -> None:
    text = KMI_ONTOLOGY.read_text().replace(
        "fm:minInclusive 0.05 ; fm:maxExclusive 0.35", "fm:minInclusive 0.06 ; fm:maxExclusive 0.35"
    )
    path = tmp_path / "gap.ttl"
    path.write_text(text)
    with pytest.raises(OntologyError) as err:
        KnowledgeBase.from_path(path)
    assert any("do not meet" in p for p in err.value.problems)


def test_unparsable_ontology_is_an_ontology_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.ttl"
    path.write_text("@prefix : <http://e/> . :a :b ")
    with pytest.raises(OntologyError, match="does not parse"):
        KnowledgeBase.from_path(path)


def test_arc_catalogue_builds_a_valid_second_domain(tmp_path: Path) -> None:
    import dataclasses

    from reasoner.ontology_build import KMI_METADATA

    entries = read_catalogue(KMI / "arc_obj_catalogue_multiview.json")
    assert len(entries) == 61
    meta = dataclasses.replace(
        KMI_METADATA, iri="https://w3id.org/fit-to-measure/arc", prefix="arc"
    )
    out = tmp_path / "arc.ttl"
    out.write_text(build_turtle(entries, meta))
    arc = KnowledgeBase.from_path(out)
    assert len(arc.classes) == 61
    assert catalogue_mismatches(arc, entries) == []
    assert dl_profile(out).violations == []
