"""Every file contract (pydantic model) as JSON Schema, shipped in ``collector.schemas_data``.

The schema files live in the repository's ``schemas/`` folder, installed as the package
``collector.schemas_data``. ``python -m collector.app.schemas`` rewrites them in a source checkout;
an installed copy is never written to, so there it needs an output folder
(``python -m collector.app.schemas OUT_DIR``). A test fails when the files are out of date.
"""

from __future__ import annotations

import json
import sys
import tomllib
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

from pydantic import BaseModel

from collector.core.errors import UsageError

SCHEMAS_PACKAGE = "collector.schemas_data"


def registry() -> dict[str, type[BaseModel]]:
    """Schema file name -> model. Each file format we write has one entry."""
    from collector.app.convert import ConvertIndex
    from collector.io.formats.parquet import CompiledParquetRow
    from collector.io.formats.ronin.info import RoninInfo
    from collector.model.dataset import BuildStamp, DatasetIndex
    from collector.model.diagnostics import SyncDiagnostics
    from collector.model.manifest import Manifest
    from collector.model.report import DatasetReport, Report

    return {
        "manifest.schema.json": Manifest,
        "sync.schema.json": SyncDiagnostics,
        "info.schema.json": RoninInfo,
        "compiled_parquet.schema.json": CompiledParquetRow,
        "report.schema.json": Report,
        "dataset_report.schema.json": DatasetReport,
        "dataset.schema.json": DatasetIndex,
        "build_stamp.schema.json": BuildStamp,
        "convert.schema.json": ConvertIndex,
    }


def render(model: type[BaseModel]) -> str:
    schema = model.model_json_schema()
    check = schema.get("$defs", {}).get("Check")
    if check is not None:  # a report's check ids are the registry's
        from collector.checks import CHECKS

        check["properties"]["id"]["enum"] = list(CHECKS)
    return json.dumps(schema, indent=2, sort_keys=True) + "\n"


def packaged() -> Traversable:
    """The shipped schema files (read-only: in site-packages after a plain install)."""
    return resources.files(SCHEMAS_PACKAGE)


def source_dir() -> Path | None:
    """The ``schemas/`` folder of the source checkout the package runs from, if it does."""
    folder = packaged()
    if not isinstance(folder, Path):
        return None
    pyproject = folder.parent / "pyproject.toml"
    try:
        project = tomllib.loads(pyproject.read_text(encoding="utf-8")).get("project", {})
    except (OSError, ValueError):
        return None
    return folder if folder.name == "schemas" and project.get("name") == "collector" else None


def export(folder: Path | None = None) -> list[Path]:
    """Write every schema into ``folder`` (default: the source checkout's ``schemas/``)."""
    if folder is None:
        folder = source_dir()
        if folder is None:
            raise UsageError(
                "collector runs from an installed package, not a source checkout: its schemas "
                "are not rewritten",
                path=str(packaged()),
                hint="pass an output folder: python -m collector.app.schemas OUT_DIR",
            )
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, model in registry().items():
        path = folder / name
        path.write_text(render(model))
        written.append(path)
    return written


def main(argv: list[str]) -> int:
    if len(argv) > 1:
        print("usage: python -m collector.app.schemas [OUT_DIR]", file=sys.stderr)
        return 2
    try:
        paths = export(Path(argv[0]) if argv else None)
    except UsageError as exc:
        print(f"collector: error: {exc.one_line()}", file=sys.stderr)
        return exc.exit_code
    for p in paths:
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
