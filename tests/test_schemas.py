"""The JSON Schemas in schemas/ are exactly what the pydantic models export."""

from __future__ import annotations

import json

import pytest

from collector.schemas import SCHEMAS_DIR, registry, render


@pytest.mark.parametrize("name", sorted(registry()))
def test_schema_file_matches_model(name: str) -> None:
    path = SCHEMAS_DIR / name
    assert path.is_file(), f"{path} missing: run python -m collector.schemas"
    assert path.read_text() == render(registry()[name]), (
        f"{path} is out of date: run python -m collector.schemas"
    )


def test_every_schema_file_has_a_model() -> None:
    on_disk = {p.name for p in SCHEMAS_DIR.glob("*.json")}
    assert on_disk == set(registry())


def test_schemas_are_valid_json_schema_documents() -> None:
    for name in registry():
        doc = json.loads((SCHEMAS_DIR / name).read_text())
        assert doc["type"] == "object"
        assert doc["properties"]
