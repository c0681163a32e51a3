"""Export every file contract (pydantic model) as JSON Schema into ``schemas/``.

``python -m collector.schemas`` rewrites the files; a test fails when they are out of date.
"""

from __future__ import annotations

import json
from pathlib import Path

from pydantic import BaseModel

SCHEMAS_DIR = Path(__file__).resolve().parent.parent / "schemas"


def registry() -> dict[str, type[BaseModel]]:
    """Schema file name -> model. Each file format we write has one entry."""
    from collector.build_models import BuildStamp, DatasetIndex
    from collector.models import Manifest
    from collector.sync.models import SyncDiagnostics
    from collector.validate.models import DatasetReport, Report
    from collector.writers.info import RoninInfo
    from collector.writers.parquet import CompiledParquetRow

    return {
        "manifest.schema.json": Manifest,
        "sync.schema.json": SyncDiagnostics,
        "info.schema.json": RoninInfo,
        "compiled_parquet.schema.json": CompiledParquetRow,
        "report.schema.json": Report,
        "dataset_report.schema.json": DatasetReport,
        "dataset.schema.json": DatasetIndex,
        "build_stamp.schema.json": BuildStamp,
    }


def render(model: type[BaseModel]) -> str:
    return json.dumps(model.model_json_schema(), indent=2, sort_keys=True) + "\n"


def export(folder: Path = SCHEMAS_DIR) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, model in registry().items():
        path = folder / name
        path.write_text(render(model))
        written.append(path)
    return written


if __name__ == "__main__":
    for p in export():
        print(p)
