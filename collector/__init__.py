"""collector: phone IMU + ground-truth recordings in, clean synchronised training data out."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("collector")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"
