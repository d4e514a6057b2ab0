"""Refusals and the JSON error shape ``{"error": {"code", "message", "allowed"}}``."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

_HTTP_CODES = {
    400: "validation",
    401: "unauthorized",
    403: "unauthorized",
    404: "not_found",
    405: "method_not_allowed",
    409: "conflict",
    422: "validation",
}


class Refusal(Exception):
    """A request the arm will not carry out; ``message`` says why and what is allowed."""

    def __init__(self, code: str, message: str, allowed: Any = None, status: int = 409) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.allowed = allowed
        self.status = status

    def body(self) -> dict:
        return error_body(self.code, self.message, self.allowed)


def error_body(code: str, message: str, allowed: Any = None) -> dict:
    return {"error": {"code": code, "message": message, "allowed": allowed}}


def _describe_validation(exc: RequestValidationError) -> str:
    parts = []
    for err in exc.errors()[:5]:
        loc = ".".join(str(p) for p in err.get("loc", ()) if p != "body")
        parts.append(f"{loc or 'body'}: {err.get('msg', 'invalid')}")
    return "; ".join(parts) or "invalid request"


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(Refusal)
    async def _refusal(_: Request, exc: Refusal) -> JSONResponse:
        return JSONResponse(exc.body(), status_code=exc.status)

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        msg = _describe_validation(exc)
        return JSONResponse(
            error_body("validation", msg, "see /docs for the request schema"), status_code=422
        )

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        code = _HTTP_CODES.get(exc.status_code, "http_error")
        return JSONResponse(
            error_body(code, str(exc.detail)), status_code=exc.status_code, headers=exc.headers
        )
