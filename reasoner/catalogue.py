"""Size catalogues in the KMi form: what the paper's authors wrote down per class.

Reads ``KMi_obj_catalogue.json`` (``has_size``, ``thinness``, ``is_flat``, ``aspect_ratio``;
a value or a list of admissible values), optionally the manual CSV with measured ranges,
and the ARC variant whose ``has_size`` entries read ``"<area>-<thickness>"``. Known data
errors are fixed here and each fix is recorded so that the ontology can say so.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

from reasoner.errors import CatalogueError
from reasoner.qualities import Area, AspectRatio, Thickness

#: Known typos in the source data: feature -> wrong value -> (right value, note).
AR_FIXES = {"WWT": "WTT"}
FLAT_FIXES = {"1s": "1"}


@dataclass(frozen=True)
class CatalogueEntry:
    """One class of a size catalogue, with its admissible qualitative values."""

    label: str
    index: int
    areas: frozenset[Area]
    thicknesses: frozenset[Thickness]
    flats: frozenset[bool]
    aspect_ratios: frozenset[AspectRatio]
    min_extent_m: tuple[float, ...] | None = None
    max_extent_m: tuple[float, ...] | None = None
    fixes: tuple[str, ...] = field(default=())


def _as_list(value: object) -> list[object]:
    return list(value) if isinstance(value, list) else [value]


def _values(entry: dict[str, object], key: str) -> list[object]:
    """The listed values of ``key``, without blanks (``""``, ``None``, ``"None"``)."""
    return [v for v in _as_list(entry.get(key)) if v not in ("", None, "None")]


def _parse(
    entry: dict[str, object], name: str, fixes: list[str]
) -> tuple[frozenset[Area], frozenset[Thickness], frozenset[bool], frozenset[AspectRatio]]:
    thin_raw, flat_raw = _values(entry, "thinness"), _values(entry, "is_flat")
    thickness_codes = {t.value for t in Thickness}
    if any(isinstance(v, bool) for v in thin_raw) and any(
        str(v) in thickness_codes for v in flat_raw
    ):
        fixes.append("Source thinness and is_flat were swapped; read each as the other.")
        thin_raw, flat_raw = flat_raw, thin_raw
    try:
        areas = {Area(str(raw).split("-")[0]) for raw in _values(entry, "has_size")}
        thick = {Thickness(str(v)) for v in thin_raw}
        flats = {v if isinstance(v, bool) else str(v).lower() in ("true", "1") for v in flat_raw}
        ars = set()
        for raw in _values(entry, "aspect_ratio"):
            value = str(raw)
            if value in AR_FIXES:
                fixes.append(
                    f"Source aspect ratio '{value}' read as '{AR_FIXES[value]}' (a typo in the "
                    "catalogue)."
                )
                value = AR_FIXES[value]
            ars.add(AspectRatio(value))
    except ValueError as exc:
        raise CatalogueError(f"class {name!r}: {exc}") from exc

    def every(feature: str, values: set[object], all_values: set[object]) -> None:
        if not values:
            fixes.append(f"The source gives no {feature}: every value is admitted.")
            values.update(all_values)

    every("front area", areas, set(Area))  # type: ignore[arg-type]
    every("thickness", thick, set(Thickness))  # type: ignore[arg-type]
    every("flatness", flats, {True, False})  # type: ignore[arg-type]
    every("aspect ratio", ars, set(AspectRatio))  # type: ignore[arg-type]
    return frozenset(areas), frozenset(thick), frozenset(flats), frozenset(ars)


@dataclass(frozen=True)
class _ManualRow:
    min_extent_m: tuple[float, ...] | None
    max_extent_m: tuple[float, ...] | None
    fixes: tuple[str, ...]


def _extents(row: dict[str, str], keys: Iterable[str]) -> tuple[float, ...] | None:
    vals = [row[k].strip() for k in keys]
    if any(v == "" for v in vals):
        return None
    return tuple(sorted((float(v) / 100.0 for v in vals), reverse=True))


def _read_manual(csv_path: Path) -> dict[str, _ManualRow]:
    """Measured min/max extents (cm in the file, metres out) and flat-column fixes by label."""
    out: dict[str, _ManualRow] = {}
    with csv_path.open(newline="") as fh:
        for row in csv.DictReader(fh):
            flat = row.get("flat", "").strip()
            fixes: tuple[str, ...] = ()
            if flat in FLAT_FIXES:
                fixes = (
                    f"Manual catalogue flat value '{flat}' read as '{FLAT_FIXES[flat]}' "
                    "(a typo in KMi_obj_catalogue_manual.csv).",
                )
            out[row["class_name"].strip()] = _ManualRow(
                _extents(row, ("w_min", "l_min", "h_min")),
                _extents(row, ("w_max", "l_max", "h_max")),
                fixes,
            )
    return out


def read_catalogue(
    json_path: Path, csv_path: Path | None = None, index_path: Path | None = None
) -> list[CatalogueEntry]:
    """Read a catalogue in the KMi form; labels use underscores (``fire_extinguisher``).

    Class indices come from ``index_path`` (``class_to_index.json``), else from an entry's
    ``label`` field (ARC), else from the order in the file.
    """
    try:
        raw = json.loads(json_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise CatalogueError(f"cannot read catalogue {json_path}: {exc}") from exc
    if not isinstance(raw, dict) or not raw:
        raise CatalogueError(f"{json_path}: expected a non-empty JSON object of classes")
    indices: dict[str, int] = {}
    if index_path is not None:
        indices = {k: int(v) for k, v in json.loads(index_path.read_text()).items()}
    manual = _read_manual(csv_path) if csv_path is not None else {}
    entries = []
    for order, (name, entry) in enumerate(raw.items(), start=1):
        if not isinstance(entry, dict):
            raise CatalogueError(f"class {name!r}: expected an object")
        label = name.strip().replace(" ", "_")
        fixes: list[str] = []
        areas, thick, flats, ars = _parse(entry, name, fixes)
        if label in indices:
            index = indices[label]
        elif str(entry.get("label", "")).isdigit():
            index = int(str(entry["label"]))
        else:
            index = order
        lo: tuple[float, ...] | None = None
        hi: tuple[float, ...] | None = None
        if label in manual:
            lo, hi = manual[label].min_extent_m, manual[label].max_extent_m
            fixes.extend(manual[label].fixes)
        dims = entry.get("dimensions")
        if isinstance(dims, list) and lo is None:
            lo = hi = tuple(sorted((float(d) for d in dims), reverse=True))
        entries.append(CatalogueEntry(label, index, areas, thick, flats, ars, lo, hi, tuple(fixes)))
    if indices and set(indices) != {e.label for e in entries}:
        missing = sorted(set(indices) ^ {e.label for e in entries})
        raise CatalogueError(f"catalogue and class index disagree on: {', '.join(missing)}")
    return sorted(entries, key=lambda e: e.index)
