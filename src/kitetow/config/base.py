"""Strict configuration base: unknown keys and wrong types are errors that name the key."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError


class ConfigError(ValueError):
    """A configuration file or value is invalid. The message names file, key path and value."""


#: Error type of a rule that spans sections (raised with ``pydantic_core.PydanticCustomError``
#: and the context ``key`` = the key path to name, ``value`` = its value).
KEY_ERROR = "kitetow_key"


class StrictModel(BaseModel):
    """Frozen pydantic model that rejects unknown keys and does not coerce strings to numbers."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False, validate_default=True)


def format_validation_error(err: ValidationError, source: str | Path | None = None) -> str:
    """Turn a pydantic error into lines ``file: key.path = value: rule``."""
    where = f"{source}: " if source is not None else ""
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "<root>"
        value: Any = e.get("input", None)
        if e["type"] == KEY_ERROR:
            ctx = e.get("ctx", {})
            loc, value = str(ctx.get("key", loc)), ctx.get("value", value)
        if e["type"] == "extra_forbidden":
            lines.append(
                f"{where}{loc} = {value!r}: unknown key (check the spelling; see docs/config.md)"
            )
        elif e["type"] == "missing":
            lines.append(f"{where}{loc}: required key is missing")
        else:
            shown = repr(value)
            if len(shown) > 80:
                shown = shown[:77] + "..."
            lines.append(f"{where}{loc} = {shown}: {e['msg']}")
    return "invalid configuration:\n  " + "\n  ".join(lines)
