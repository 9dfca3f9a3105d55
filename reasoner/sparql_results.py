"""Running SPARQL on the embedded store safely, and writing its results.

* :func:`forbidden_operations` finds ``SERVICE`` (federation) and ``LOAD`` (fetch a URL)
  in query or update text, after SPARQL's ``\\u`` escapes are undone and strings, IRIs and
  comments are removed, so that neither can make the server fetch anything: oxigraph would.
* :func:`run_query` evaluates with a deadline and a result cap, and writes SELECT/ASK
  results as SPARQL JSON, XML, CSV or TSV and CONSTRUCT/DESCRIBE results as any RDF syntax.
"""

from __future__ import annotations

import csv
import io
import json
import re
import time
from collections.abc import Iterable
from dataclasses import dataclass
from xml.sax.saxutils import escape, quoteattr

import pyoxigraph as ox

from reasoner.errors import FitMeasureError, InvalidInput


class QueryRefused(InvalidInput):
    """A query or update that the endpoint will not run (SERVICE, LOAD, ...)."""


class QueryTooExpensive(FitMeasureError):
    """Past the time budget or the result cap."""


class QuerySyntaxError(InvalidInput):
    """The text is not SPARQL, or the protocol request contradicts it (HTTP 400)."""


_ESCAPE = re.compile(r"\\u([0-9A-Fa-f]{4})|\\U([0-9A-Fa-f]{8})")
# strings (long and short), IRIs and comments, which may mention the keywords harmlessly
_NOISE = re.compile(
    r'"""(?:[^"\\]|\\.|"(?!""))*"""'
    r"|'''(?:[^'\\]|\\.|'(?!''))*'''"
    r'|"(?:[^"\\\n]|\\.)*"'
    r"|'(?:[^'\\\n]|\\.)*'"
    r"|<[^<>\"{}|^`\\\s]*>"
    r"|#[^\n]*",
)
_KEYWORD = re.compile(r"(?<![\w:?$\\-])(SERVICE|LOAD)(?![\w:-])", re.IGNORECASE)


def forbidden_operations(text: str) -> list[str]:
    """The forbidden keywords (upper case) that ``text`` uses as SPARQL keywords."""

    def unescape(m: re.Match[str]) -> str:
        try:
            return chr(int(m.group(1) or m.group(2), 16))
        except ValueError:
            return ""

    clean = _NOISE.sub(" ", _ESCAPE.sub(unescape, text))
    return sorted({m.group(1).upper() for m in _KEYWORD.finditer(clean)})


# every token that matters for finding an update's WHERE clauses, with its position
_TOKEN = re.compile(
    r'(?P<skip>"""(?:[^"\\]|\\.|"(?!""))*"""|\'\'\'(?:[^\'\\]|\\.|\'(?!\'\'))*\'\'\''
    r'|"(?:[^"\\\n]|\\.)*"|\'(?:[^\'\\\n]|\\.)*\'|<[^<>"{}|^`\\\s]*>|#[^\n]*)'
    r"|(?P<brace>[{}])|(?P<word>[A-Za-z_][\w-]*)",
)


def with_using(update: str, using: list[str], using_named: list[str]) -> str:
    """``update`` with the protocol's ``using-graph-uri``/``using-named-graph-uri`` applied.

    The SPARQL 1.1 Protocol gives them the meaning of USING / USING NAMED clauses on every
    DELETE/INSERT ... WHERE operation, and forbids them with an update that has its own USING
    or WITH clauses (then: :class:`QuerySyntaxError`, HTTP 400).
    """
    if not using and not using_named:
        return update
    clauses = "".join(f"USING <{parse_graph_names([g])[0].value}> " for g in using)
    clauses += "".join(f"USING NAMED <{parse_graph_names([g])[0].value}> " for g in using_named)
    out, last, depth, previous = [], 0, 0, ""
    for m in _TOKEN.finditer(update):
        if m.group("skip"):
            continue
        token = m.group("brace") or m.group("word")
        if token == "{":
            depth += 1
        elif token == "}":
            depth -= 1
        elif depth == 0 and token.upper() in ("USING", "WITH"):
            raise QuerySyntaxError(
                "the request gives using-graph-uri/using-named-graph-uri and the update has "
                f"its own {token.upper()} clause"
            )
        elif depth == 0 and token.upper() == "WHERE" and previous == "}":
            out += [update[last : m.start()], clauses]
            last = m.start()
        if depth == 0:
            previous = token
    return "".join([*out, update[last:]])


def check_allowed(text: str) -> None:
    found = forbidden_operations(text)
    if "SERVICE" in found:
        raise QueryRefused("SERVICE (federated query) is not allowed on this endpoint")
    if "LOAD" in found:
        raise QueryRefused("LOAD is not allowed on this endpoint: it would fetch a URL")


RESULT_MEDIA = {
    "application/sparql-results+json": "json",
    "application/sparql-results+xml": "xml",
    "text/csv": "csv",
    "text/tab-separated-values": "tsv",
    "application/json": "json",
    "application/xml": "xml",
}
GRAPH_MEDIA = {
    "text/turtle": ox.RdfFormat.TURTLE,
    "application/n-triples": ox.RdfFormat.N_TRIPLES,
    "application/rdf+xml": ox.RdfFormat.RDF_XML,
    "application/ld+json": ox.RdfFormat.JSON_LD,
    "text/plain": ox.RdfFormat.N_TRIPLES,
}


@dataclass(frozen=True)
class Limits:
    timeout_s: float
    max_results: int


def _json_term(t: object) -> dict[str, str]:
    if isinstance(t, ox.NamedNode):
        return {"type": "uri", "value": t.value}
    if isinstance(t, ox.BlankNode):
        return {"type": "bnode", "value": t.value}
    if isinstance(t, ox.Literal):
        out = {"type": "literal", "value": t.value}
        if t.language:
            out["xml:lang"] = t.language
        elif t.datatype.value != "http://www.w3.org/2001/XMLSchema#string":
            out["datatype"] = t.datatype.value
        return out
    if isinstance(t, ox.Triple):
        return {  # SPARQL 1.2 / RDF-star form
            "type": "triple",
            "value": {  # type: ignore[dict-item]
                "subject": _json_term(t.subject),
                "predicate": _json_term(t.predicate),
                "object": _json_term(t.object),
            },
        }
    raise TypeError(f"unexpected term {t!r}")


def _xml_term(t: object) -> str:
    if isinstance(t, ox.NamedNode):
        return f"<uri>{escape(t.value)}</uri>"
    if isinstance(t, ox.BlankNode):
        return f"<bnode>{escape(t.value)}</bnode>"
    if isinstance(t, ox.Literal):
        if t.language:
            return f"<literal xml:lang={quoteattr(t.language)}>{escape(t.value)}</literal>"
        if t.datatype.value != "http://www.w3.org/2001/XMLSchema#string":
            return f"<literal datatype={quoteattr(t.datatype.value)}>{escape(t.value)}</literal>"
        return f"<literal>{escape(t.value)}</literal>"
    if isinstance(t, ox.Triple):
        return (
            f"<triple><subject>{_xml_term(t.subject)}</subject><predicate>"
            f"{_xml_term(t.predicate)}</predicate><object>{_xml_term(t.object)}</object></triple>"
        )
    raise TypeError(f"unexpected term {t!r}")


def _csv_term(t: object) -> str:
    if t is None:
        return ""
    if isinstance(t, ox.BlankNode):
        return f"_:{t.value}"
    if isinstance(t, ox.NamedNode | ox.Literal):
        return t.value
    return str(t)


def _collect(
    rows: Iterable[object], limits: Limits, started: float
) -> tuple[list[object], str | None]:
    """The rows, or why collecting stopped (over the cap or the time budget).

    It does not raise: pyoxigraph's result iterators must be dropped on the thread that made
    them, and a traceback would carry this one to whoever handles the error.
    """
    out = []
    for row in rows:
        out.append(row)
        if len(out) > limits.max_results:
            return out, f"the result has more than {limits.max_results} rows"
        if len(out) % 256 == 0 and time.monotonic() - started > limits.timeout_s:
            return out, f"the query ran longer than {limits.timeout_s} s"
    if time.monotonic() - started > limits.timeout_s:
        return out, f"the query ran longer than {limits.timeout_s} s"
    return out, None


def write_solutions(variables: list[str], rows: list[list[object]], fmt: str) -> bytes:
    if fmt == "json":
        bindings = [
            {v: _json_term(t) for v, t in zip(variables, row, strict=True) if t is not None}
            for row in rows
        ]
        return json.dumps({"head": {"vars": variables}, "results": {"bindings": bindings}}).encode()
    if fmt == "xml":
        parts = [
            '<?xml version="1.0"?>\n<sparql xmlns="http://www.w3.org/2005/sparql-results#"><head>',
            *(f"<variable name={quoteattr(v)}/>" for v in variables),
            "</head><results>",
        ]
        for row in rows:
            parts.append("<result>")
            parts += [
                f"<binding name={quoteattr(v)}>{_xml_term(t)}</binding>"
                for v, t in zip(variables, row, strict=True)
                if t is not None
            ]
            parts.append("</result>")
        parts.append("</results></sparql>")
        return "".join(parts).encode()
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\r\n")
        w.writerow(variables)
        for row in rows:
            w.writerow([_csv_term(t) for t in row])
        return buf.getvalue().encode()
    # TSV: terms in their SPARQL/Turtle form
    lines = ["\t".join(f"?{v}" for v in variables)]
    lines += ["\t".join("" if t is None else str(t) for t in row) for row in rows]
    return ("\n".join(lines) + "\n").encode()


def write_boolean(value: bool, fmt: str) -> bytes:
    if fmt == "json":
        return json.dumps({"head": {}, "boolean": value}).encode()
    if fmt == "xml":
        return (
            '<?xml version="1.0"?>\n<sparql xmlns="http://www.w3.org/2005/sparql-results#">'
            f"<head/><boolean>{'true' if value else 'false'}</boolean></sparql>"
        ).encode()
    return ("true\n" if value else "false\n").encode()


def parse_graph_names(values: list[str]) -> list[ox.NamedNode]:
    try:
        return [ox.NamedNode(v) for v in values]
    except ValueError as exc:
        raise InvalidInput(f"not an IRI: {exc}") from None


def query_kind(result: object) -> str:
    if isinstance(result, ox.QueryBoolean):
        return "boolean"
    if isinstance(result, ox.QueryTriples):
        return "graph"
    return "solutions"


def run_query(
    store: ox.Store,
    text: str,
    limits: Limits,
    default_graphs: list[str] | None = None,
    named_graphs: list[str] | None = None,
    base_iri: str | None = None,
) -> tuple[str, object]:
    """Evaluate ``text``; returns its kind (solutions/boolean/graph) and collected results."""
    check_allowed(text)
    started = time.monotonic()
    kwargs: dict[str, object] = {"base_iri": base_iri}
    if default_graphs:
        kwargs["default_graph"] = parse_graph_names(default_graphs)
    if named_graphs:
        kwargs["named_graphs"] = parse_graph_names(named_graphs)
    problem: str | None = None
    failure: type[FitMeasureError] = QueryTooExpensive
    payload: object = None
    kind = "solutions"
    try:
        result = store.query(text, **kwargs)  # type: ignore[arg-type]
        kind = query_kind(result)
        if kind == "boolean":
            payload = bool(result)
        else:
            collected, problem = _collect(result, limits, started)  # type: ignore[arg-type]
            if kind == "graph":
                payload = collected
            else:
                names = [v.value for v in result.variables]  # type: ignore[union-attr]
                payload = (names, [[sol[v] for v in names] for sol in collected])  # type: ignore[index]
            del collected
        del result  # on this thread: pyoxigraph's iterators must not travel
    except SyntaxError as exc:
        problem, failure = f"SPARQL syntax error: {exc}", QuerySyntaxError
    except OSError as exc:  # evaluation errors oxigraph reports as OSError
        problem, failure = f"query evaluation failed: {exc}", InvalidInput
    if problem is not None:
        raise failure(problem)
    return kind, payload


def serialise(kind: str, payload: object, media: str) -> bytes:
    if kind == "graph":
        return ox.serialize(payload, format=GRAPH_MEDIA[media]) or b""  # type: ignore[arg-type]
    fmt = RESULT_MEDIA[media]
    if kind == "boolean":
        return write_boolean(bool(payload), fmt)
    variables: list[str] = payload[0]  # type: ignore[index]
    rows: list[list[object]] = payload[1]  # type: ignore[index]
    return write_solutions(variables, rows, fmt)


def run_update(
    store: ox.Store,
    text: str,
    base_iri: str | None = None,
    using: list[str] | None = None,
    using_named: list[str] | None = None,
) -> None:
    check_allowed(text)
    text = with_using(text, using or [], using_named or [])
    try:
        store.update(text, base_iri=base_iri)
    except SyntaxError as exc:
        raise QuerySyntaxError(f"SPARQL syntax error: {exc}") from None
    except OSError as exc:
        raise InvalidInput(f"update failed: {exc}") from None
