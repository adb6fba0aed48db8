"""Property-based API tests generated from the OpenAPI schema: no 5xx, answers conform."""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.specs.openapi.checks import negative_data_rejection, positive_data_acceptance

from backend.app import create_app
from backend.session import Session

_PROJECT = Path(tempfile.mkdtemp(prefix="itasc-schemathesis-")) / "trace_line"
shutil.copytree(Path(__file__).resolve().parents[2] / "projects" / "trace_line", _PROJECT)
SESSION = Session.open(_PROJECT)
# the ASGI client calls itself "testserver": a name the Host allow-list must be told of
schema = schemathesis.openapi.from_asgi(
    "/openapi.json", create_app(SESSION, allow_hosts=["testserver"])
)


@pytest.fixture(scope="module", autouse=True)
def running_session() -> Iterator[None]:
    SESSION.start()  # the ASGI transport does not run the app's lifespan
    yield
    SESSION.close()
    shutil.rmtree(_PROJECT.parent, ignore_errors=True)


@schema.parametrize()
@settings(max_examples=8, deadline=None, suppress_health_check=list(HealthCheck),
          derandomize=True)
def test_api_conforms_and_never_fails_with_5xx(case: Any) -> None:
    """All default checks (no 5xx, documented status codes, response schemas, headers)
    except two that do not fit a semantic API: schema-valid requests naming elements that do
    not exist are refused with 4xx by design, and pydantic's lax mode accepts some values
    the JSON Schema does not show (``false`` for a number)."""
    case.call_and_validate(excluded_checks=[positive_data_acceptance, negative_data_rejection])
