"""Output formats: each a writer of the format-neutral compiled segment (``collector.compiled``).

``collector.writers.base`` holds the writer protocol and the registry (built-ins plus the
``collector.writers`` entry points); ``get_writer(name)`` returns one, ``registered()`` lists them.
This package module imports nothing, so ``--formats`` is checked without importing the writers.
"""

DEFAULT_FORMATS: tuple[str, ...] = ("ronin", "parquet", "imunet")
