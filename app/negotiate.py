"""HTTP content negotiation with q-values (RFC 9110 section 12.5.1)."""

from __future__ import annotations

from collections.abc import Sequence


def parse_accept(header: str | None) -> list[tuple[str, float]]:
    """Media ranges with their q-values, best first (stable for equal q)."""
    if not header:
        return [("*/*", 1.0)]
    out = []
    for i, part in enumerate(header.split(",")):
        fields = [f.strip() for f in part.split(";")]
        media = fields[0].lower()
        if not media:
            continue
        q = 1.0
        for f in fields[1:]:
            key, _, value = f.partition("=")
            if key.strip().lower() == "q":
                try:
                    q = float(value)
                except ValueError:
                    q = 0.0
        out.append((i, media, max(0.0, min(q, 1.0))))
    out.sort(key=lambda t: (-t[2], t[0]))
    return [(m, q) for _, m, q in out]


def _matches(range_: str, offered: str) -> int:
    """Specificity of the match (3 exact, 2 type/*, 1 */*), 0 when it does not match."""
    if range_ == offered:
        return 3
    rtype, _, rsub = range_.partition("/")
    otype, _, _ = offered.partition("/")
    if rsub == "*" and rtype == otype:
        return 2
    if range_ == "*/*":
        return 1
    return 0


def choose(header: str | None, offered: Sequence[str]) -> str | None:
    """The offered media type the client prefers most, None when it accepts none of them.

    The q-value of an offered type is that of the most specific range matching it; among
    equal q-values the server's order of ``offered`` decides.
    """
    ranges = parse_accept(header)
    best: tuple[float, int, str] | None = None
    for pos, media in enumerate(offered):
        spec, q = 0, -1.0
        for r, rq in ranges:
            s = _matches(r, media)
            if s > spec:
                spec, q = s, rq
        if spec and q > 0:
            key = (q, -pos, media)
            if best is None or key[:2] > best[:2]:
                best = key
    return best[2] if best else None
