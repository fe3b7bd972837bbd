"""docs/config.md documents every field of RunConfig, and nothing that is not one."""

from __future__ import annotations

import re
from pathlib import Path

from pydantic import BaseModel

from icac.services.config import RunConfig

DOC = Path(__file__).resolve().parent.parent / "docs" / "config.md"


def leaf_paths(model: BaseModel, prefix: str = "") -> set[str]:
    paths: set[str] = set()
    for name in type(model).model_fields:
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            paths |= leaf_paths(value, f"{prefix}{name}.")
        else:
            paths.add(prefix + name)
    return paths


def documented_paths(text: str) -> set[str]:
    """The first column of every field table: | `dotted.path` | ..."""
    return set(re.findall(r"^\| `([a-z_][\w.]*)` \|", text, flags=re.MULTILINE))


def test_every_field_is_documented_and_every_documented_field_exists() -> None:
    fields = leaf_paths(RunConfig())
    documented = documented_paths(DOC.read_text())
    assert fields - documented == set(), "fields missing from docs/config.md"
    assert documented - fields == set(), "docs/config.md names fields RunConfig does not have"
