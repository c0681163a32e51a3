"""collector: phone IMU + ground-truth recordings in, clean synchronised training data out."""

#: The package's version, also its distribution's (pyproject.toml reads it from here): a literal,
#: as importlib.metadata costs every command 60 ms of start-up to look it up.
__version__ = "0.1.0"
