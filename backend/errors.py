"""Errors on the wire: every 4xx/5xx answer is ``{"error": {"code", "message", "path"}}``.

Bad input never produces a 500: request validation errors become 422 with the path of the
offending field, refused commands the status of their code; a 500 means a bug.
"""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.commands import CommandError

logger = logging.getLogger(__name__)

#: HTTP status of each error code.
STATUS_OF_CODE = {
    "invalid": 422,
    "invalid_project": 422,
    "validation_error": 422,
    "not_found": 404,
    "conflict": 409,
    "forbidden": 403,
    "unauthorized": 401,
    "too_large": 413,
    "unavailable": 503,
}

_CODE_OF_STATUS = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    409: "conflict",
    413: "too_large",
    415: "unsupported_media_type",
    422: "validation_error",
}


class ErrorDetail(BaseModel):
    """What went wrong."""

    code: str = Field(examples=["not_found"], description="machine-readable reason")
    message: str = Field(examples=["unknown task 'CC_Foo' (tasks: CC_TraceLine)"])
    path: str = Field(default="", examples=["body.kp"], description="offending field, or ''")


class ErrorResponse(BaseModel):
    """The body of every error answer."""

    error: ErrorDetail


def error_response(status: int, code: str, message: str, path: str = "") -> JSONResponse:
    """A JSON error answer."""
    body = ErrorResponse(error=ErrorDetail(code=code, message=message, path=path))
    return JSONResponse(body.model_dump(), status_code=status)


#: OpenAPI ``responses`` for routes that may refuse input.
ERROR_RESPONSES: dict[int | str, dict[str, object]] = {
    400: {"model": ErrorResponse, "description": "unreadable request body"},
    401: {"model": ErrorResponse, "description": "token missing or wrong"},
    403: {"model": ErrorResponse, "description": "cross-origin request, or path outside"},
    404: {"model": ErrorResponse, "description": "unknown element"},
    409: {"model": ErrorResponse, "description": "not possible in the current state"},
    413: {"model": ErrorResponse, "description": "request body too large"},
    422: {"model": ErrorResponse, "description": "invalid input"},
    503: {"model": ErrorResponse, "description": "the session's runner is not available"},
}


def allowed_methods(request: Request) -> list[str]:
    """Every method some route of the app serves at the request's path (for ``Allow``)."""
    path = request.url.path
    methods: set[str] = set()
    for route in request.app.routes:
        regex = getattr(route, "path_regex", None)
        if regex is not None and regex.match(path):
            methods |= set(getattr(route, "methods", None) or ())
    return sorted(methods)


def install_error_handlers(app: FastAPI) -> None:
    """Make every error of ``app`` answer in the common format."""

    @app.exception_handler(CommandError)
    async def _command_error(_request: Request, error: CommandError) -> JSONResponse:
        status = STATUS_OF_CODE.get(error.code, 422)
        return error_response(status, error.code, str(error), error.path)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_request: Request, error: RequestValidationError) -> JSONResponse:
        problems = error.errors()
        first = problems[0] if problems else {}
        path = ".".join(str(part) for part in first.get("loc", ()))
        message = "; ".join(
            f"{'.'.join(str(p) for p in e.get('loc', ()))}: {e.get('msg', '')}"
            for e in problems[:10]
        )
        return error_response(422, "validation_error", message or "invalid request", path)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, error: StarletteHTTPException) -> JSONResponse:
        code = _CODE_OF_STATUS.get(error.status_code, f"http_{error.status_code}")
        response = error_response(error.status_code, code, str(error.detail))
        for key, value in (error.headers or {}).items():
            response.headers[key] = value
        if error.status_code == 405:
            response.headers["allow"] = ", ".join(allowed_methods(request))
        return response

    @app.exception_handler(Exception)
    async def _internal_error(_request: Request, error: Exception) -> JSONResponse:
        logger.exception("internal error")
        return error_response(500, "internal", f"internal error: {type(error).__name__}")
