"""From a depth crop to the physical size of the object it shows (and, optionally, an image matcher)."""
