"""A bounded schemathesis run against the service's own OpenAPI schema: never a 5xx.

The operations' strategies are driven by Hypothesis directly (schemathesis's pytest plugin
does not run under pytest 9).
"""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

from tests.conftest import LiveServer

MAX_EXAMPLES = 40


def _ctype(response) -> str:  # type: ignore[no-untyped-def]
    value = response.headers.get("content-type", "")
    return value[0] if isinstance(value, list) else value


def test_no_server_errors_and_problems_for_every_4xx(live_server: LiveServer) -> None:
    schema = schemathesis.openapi.from_url(f"{live_server.url}/openapi.json")
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) >= 8
    failures: list[str] = []
    for op in operations:

        @given(case=op.as_strategy())
        @settings(
            max_examples=MAX_EXAMPLES,
            deadline=None,
            suppress_health_check=list(HealthCheck),
            database=None,
        )
        def run(case) -> None:  # type: ignore[no-untyped-def]
            response = case.call(timeout=30)
            label = f"{case.method} {case.formatted_path}"
            if response.status_code >= 500:
                failures.append(f"{label}: {response.status_code} {response.text[:200]}")
            elif response.status_code >= 400 and not _ctype(response).startswith(
                "application/problem+json"
            ):
                failures.append(f"{label}: {response.status_code} without problem+json")

        run()
    if failures:
        pytest.fail("\n".join(sorted(set(failures))[:20]))
