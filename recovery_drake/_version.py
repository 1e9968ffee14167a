"""The package version, from the installed distribution's metadata (no Drake import)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("recovery_drake")
except PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"
