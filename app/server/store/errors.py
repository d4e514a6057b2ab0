"""The store's refusals; ``code``/``status``/``allowed`` follow the API error shape."""

from __future__ import annotations

from typing import Any


class StoreError(Exception):
    """A refused store operation."""

    code = "validation"
    status = 422

    def __init__(self, message: str, allowed: Any = None) -> None:
        super().__init__(message)
        self.message = message
        self.allowed = allowed


class NotFound(StoreError):
    code = "not_found"
    status = 404


class Conflict(StoreError):
    code = "conflict"
    status = 409


class Invalid(StoreError):
    code = "validation"
    status = 422


class SchemaTooNew(RuntimeError):
    """The file was written by a newer armpendant; we refuse to guess how to read it."""
