"""Output formats: RoNIN HDF5 (+ info.json), Parquet, IMUNet CSV, behind one Writer interface.

``collector.writers.base.get_writer(name)`` returns a writer from the registry and
``registered()`` lists them. This package module imports nothing itself, so that
:mod:`collector.writers.info` can be imported by the sync stage without a cycle.
"""

DEFAULT_FORMATS: tuple[str, ...] = ("ronin", "parquet", "imunet")
