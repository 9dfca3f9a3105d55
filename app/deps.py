"""Request-scoped dependencies."""

from __future__ import annotations

from fastapi import Request

from app.state import KBHolder
from reasoner.kb import KnowledgeBase


def current_kb(request: Request) -> KnowledgeBase:
    """The knowledge base for this request (taken once: a reload never splits a request)."""
    holder: KBHolder = request.app.state.kb
    return holder.kb
