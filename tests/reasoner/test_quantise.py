"""Quantisation at every boundary of the ontology's thresholds."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from reasoner.errors import InvalidInput
from reasoner.kb import KnowledgeBase
from reasoner.qualities import Area, AspectRatio, Thickness
from reasoner.quantise import area_bin, aspect_ratio, is_flat, quantise, thickness_bin


@pytest.mark.parametrize(
    ("area", "expected"),
    [
        (0.0, Area.XS),
        (0.0069999, Area.XS),
        (0.007, Area.SMALL),  # a bin includes its lower bound
        (0.0499999, Area.SMALL),
        (0.05, Area.MEDIUM),
        (0.35, Area.LARGE),
        (0.7899, Area.LARGE),
        (0.79, Area.XL),
        (100.0, Area.XL),
    ],
)
def test_area_bins(kb: KnowledgeBase, area: float, expected: Area) -> None:
    assert area_bin(area, kb.thresholds) is expected


@pytest.mark.parametrize(
    ("depth", "expected", "flat"),
    [
        (0.0, Thickness.FLAT, True),
        (0.1, Thickness.FLAT, True),  # a thickness bin includes its upper bound
        (0.1000001, Thickness.THIN, False),
        (0.2, Thickness.THIN, False),
        (0.2000001, Thickness.THICK, False),
        (0.4, Thickness.THICK, False),
        (0.4000001, Thickness.BULKY, False),
        (3.0, Thickness.BULKY, False),
    ],
)
def test_thickness_and_flatness_bins(
    kb: KnowledgeBase, depth: float, expected: Thickness, flat: bool
) -> None:
    assert thickness_bin(depth, kb.thresholds) is expected
    assert is_flat(depth, kb.thresholds) is flat


@pytest.mark.parametrize(
    ("w", "h", "expected"),
    [
        (100, 140, AspectRatio.TTW),  # h/w = ω exactly
        (100, 139, AspectRatio.EQ),
        (100, 100, AspectRatio.EQ),  # h >= w but below ω
        (140, 100, AspectRatio.WTT),
        (139, 100, AspectRatio.EQ),
        (1, 1000, AspectRatio.TTW),
    ],
)
def test_aspect_ratio(kb: KnowledgeBase, w: int, h: int, expected: AspectRatio) -> None:
    assert aspect_ratio(w, h, kb.thresholds) is expected


def test_bad_measurements_are_refused(kb: KnowledgeBase) -> None:
    with pytest.raises(InvalidInput):
        area_bin(-1.0, kb.thresholds)
    with pytest.raises(InvalidInput):
        thickness_bin(math.nan, kb.thresholds)
    with pytest.raises(InvalidInput):
        aspect_ratio(0, 10, kb.thresholds)


@given(st.floats(0, 10), st.floats(0, 10))
def test_area_bins_are_monotone(kb: KnowledgeBase, a: float, b: float) -> None:
    th = kb.thresholds
    order = list(Area)
    lo, hi = sorted((a, b))
    assert order.index(area_bin(lo, th)) <= order.index(area_bin(hi, th))


@given(st.floats(0, 5), st.floats(0, 5))
def test_thickness_bins_are_monotone(kb: KnowledgeBase, a: float, b: float) -> None:
    th = kb.thresholds
    order = list(Thickness)
    lo, hi = sorted((a, b))
    assert order.index(thickness_bin(lo, th)) <= order.index(thickness_bin(hi, th))
    assert not (is_flat(hi, th) and not is_flat(lo, th))


def test_an_edited_threshold_changes_quantisation(tmp_path, kb: KnowledgeBase) -> None:  # type: ignore[no-untyped-def]
    from ontology import KMI_ONTOLOGY

    text = KMI_ONTOLOGY.read_text()
    text = text.replace(
        "fm:minInclusive 0.007 ; fm:maxExclusive 0.05",
        "fm:minInclusive 0.007 ; fm:maxExclusive 0.06",
    )
    text = text.replace(
        "fm:minInclusive 0.05 ; fm:maxExclusive 0.35", "fm:minInclusive 0.06 ; fm:maxExclusive 0.35"
    )
    path = tmp_path / "edited.ttl"
    path.write_text(text)
    edited = KnowledgeBase.from_path(path)
    assert area_bin(0.055, kb.thresholds) is Area.MEDIUM
    assert area_bin(0.055, edited.thresholds) is Area.SMALL
    q = quantise(0.055, 0.05, 100, 100, edited.thresholds)
    assert (q.area, q.thickness, q.flat, q.aspect_ratio) == (
        Area.SMALL,
        Thickness.FLAT,
        True,
        AspectRatio.EQ,
    )


def test_scaled_area_thresholds_are_written_to_the_ontology(kb: KnowledgeBase) -> None:
    import pyoxigraph as ox

    from ontology import KMI_ONTOLOGY
    from reasoner.ontology_edit import scale_area_thresholds

    scaled = scale_area_thresholds(KMI_ONTOLOGY.read_text(), 2.0)
    other = KnowledgeBase.from_bytes(scaled.encode(), ox.RdfFormat.TURTLE)
    assert [b.upper for b in other.thresholds.area[:-1]] == [0.014, 0.1, 0.7, 1.58]
    assert other.thresholds.thickness == kb.thresholds.thickness
    assert other.plausible_set({}) == kb.plausible_set({})
