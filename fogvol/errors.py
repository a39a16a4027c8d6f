"""User-facing errors: one line that names the file, the field and the value."""

from __future__ import annotations

import math
import reprlib

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother, _REPR.maxlong = 3, 60, 60, 40
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = 6


class FogvolError(Exception):
    """An error a user can act on. ``str()`` is the one line the CLI prints."""

    def __init__(self, message: str, *, file: str | None = None, field: str | None = None, value=None):
        self.file = file
        self.field = field
        self.value = value
        self.reason = message
        super().__init__(message)

    def __str__(self) -> str:
        where = []
        if self.file:
            where.append(str(self.file))
        if self.field:
            where.append(f"{self.field} = {show(self.value)}")
        prefix = ": ".join(where)
        return f"{prefix}: {self.reason}" if prefix else self.reason


class FieldError(FogvolError):
    """Raised by the dataclasses' own validation; the scene loader adds the file and table path."""

    def __init__(self, field: str, value, message: str):
        super().__init__(message, field=field, value=value)

    def located(self, file: str | None, prefix: str | None) -> FogvolError:
        field = f"{prefix}.{self.field}" if prefix else self.field
        return FogvolError(self.reason, file=file, field=field, value=self.value)


def show(value) -> str:
    """A short, one-line rendering of a value for error messages."""
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"<an integer of {int(value.bit_length() * 0.30103) + 1} digits>"
    try:
        text = _REPR.repr(value)  # bounded in depth and length: a deeply nested value prints short
    except Exception:  # noqa: BLE001 (a value whose repr fails still gets a message)
        text = f"<{type(value).__name__}>"
    text = " ".join(text.split())
    return text if len(text) <= 80 else text[:77] + "..."
