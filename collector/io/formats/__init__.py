"""Output formats: each a writer of the format-neutral compiled segment
(``collector.model.compiled``).

``collector.io.formats.base`` holds the writer protocol and the registry (built-ins plus the
``collector.writers`` entry points); ``get_writer(name)`` returns one, ``registered()`` lists
them.
This package module imports nothing, so ``--formats`` is checked without importing the writers.
"""

DEFAULT_FORMATS: tuple[str, ...] = ("ronin", "parquet", "imunet")
#: The built-in writers, as ``module:class`` like an entry point's value.
BUILTIN: dict[str, str] = {
    "ronin": "collector.io.formats.ronin.hdf5:RoninHdf5Writer",
    "parquet": "collector.io.formats.parquet:ParquetWriter",
    "imunet": "collector.io.formats.imunet_csv:ImunetCsvWriter",
    "tum": "collector.io.formats.tum:TumWriter",
    "tlio": "collector.io.formats.tlio:TlioWriter",
}


def format_names(text: str) -> list[str]:
    """The names of a ``--formats`` list (comma-separated, blanks ignored), unchecked."""
    return [n.strip() for n in text.split(",") if n.strip()]
