"""Where the knowledge base comes from: the ontology file into the embedded store."""

from __future__ import annotations

from pathlib import Path

from app.settings import Settings
from reasoner.kb import KnowledgeBase


def open_store(settings: Settings) -> tuple[KnowledgeBase, Path | None]:
    """Load the configured ontology; returns the KB and the file to watch."""
    path = Path(settings.ontology)
    return KnowledgeBase.from_path(path), path
