"""The service's one error type for bad input: ``InputError`` names the field, says what is wrong
and what is allowed.

Models (cross-field checks and configured caps), the theory's argument checks and the kernel
binding's parameter check all raise it; the API turns it into the same body as pydantic's own
validation errors: ``{"detail": [{"field", "loc", "msg", "type", "allowed"}]}`` with status
``status`` (422 unless said otherwise).  No layer parses another layer's message text to find the
field: the raiser knows it and says it.
"""
from __future__ import annotations


class InputError(ValueError):
    """Bad input for ``field``: ``message`` says what is wrong, ``allowed`` what is accepted
    (for example "[0, 1]"; None when the field's documented range says it all)."""

    def __init__(self, field: str, message: str, allowed: str | None = None, status: int = 422):
        self.field, self.message, self.allowed, self.status = field, message, allowed, status
        super().__init__(f"{field}: {message}")

    def problem(self) -> dict[str, object]:
        """The error as one entry of a 422 body's ``detail`` list."""
        return {"field": self.field, "loc": [self.field], "msg": str(self),
                "type": "value_error", "allowed": self.allowed}


__all__ = ["InputError"]
