"""The domain's error hierarchy; the HTTP layer maps each kind to a status in one place."""

from __future__ import annotations


class FitMeasureError(Exception):
    """Base of every error the domain raises on purpose."""


class InvalidInput(FitMeasureError):
    """The caller sent something unusable (maps to 422)."""


class UnknownLabels(InvalidInput):
    """Ranking labels that the knowledge base does not know."""

    def __init__(self, labels: list[str]) -> None:
        self.labels = sorted(set(labels))
        super().__init__(f"unknown class labels: {', '.join(self.labels)}")


class InputTooLarge(InvalidInput):
    """An input beyond a configured limit (maps to 413)."""


class OntologyError(FitMeasureError):
    """An ontology that fails to parse, validate or describe its classes."""

    def __init__(self, message: str, problems: list[str] | None = None) -> None:
        self.problems = problems or []
        super().__init__(message)


class CatalogueError(FitMeasureError):
    """A size catalogue that cannot be turned into an ontology."""
