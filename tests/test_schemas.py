"""The shipped JSON Schemas are exactly what the pydantic models export."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from collector.app import schemas
from collector.app.schemas import packaged, registry, render
from collector.core.errors import UsageError

REPO_SCHEMAS = Path(__file__).resolve().parents[1] / "schemas"


@pytest.mark.parametrize("name", sorted(registry()))
def test_schema_file_matches_model(name: str) -> None:
    entry = packaged() / name
    assert entry.is_file(), f"{name} missing: run python -m collector.app.schemas"
    assert entry.read_text() == render(registry()[name]), (
        f"{name} is out of date: run python -m collector.app.schemas"
    )


def test_every_schema_file_has_a_model() -> None:
    shipped = {e.name for e in packaged().iterdir() if e.name.endswith(".json")}
    assert shipped == set(registry())


def test_schemas_are_valid_json_schema_documents() -> None:
    for name in registry():
        doc = json.loads((packaged() / name).read_text())
        assert doc["type"] == "object"
        assert doc["properties"]


def test_the_source_checkout_is_where_schemas_are_rewritten() -> None:
    assert schemas.source_dir() == REPO_SCHEMAS  # the test suite runs from a checkout


def test_an_installed_copy_is_never_written_without_an_output_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(schemas, "source_dir", lambda: None)
    with pytest.raises(UsageError, match="OUT_DIR"):
        schemas.export()
    assert schemas.main([str(tmp_path / "out")]) == 0
    assert {p.name for p in (tmp_path / "out").iterdir()} == set(registry())


def test_every_file_we_write_is_described_in_the_docs() -> None:
    from collector.io.formats.base import registered

    text = (REPO_SCHEMAS.parent / "docs" / "reference" / "outputs.md").read_text()
    names = {f for w in registered().values() for f in w.files}
    names |= {m.FILE_NAME for m in registry().values() if hasattr(m, "FILE_NAME")}
    names |= set(registered())  # the --formats names
    missing = sorted(n for n in names if f"`{n}`" not in text)
    assert not missing, f"docs/reference/outputs.md does not describe {missing}"
