"""Depth crop to physical size; the optional image matcher."""
