"""The installed sarl's version, for every artifact that records it (no other import)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("sarl")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"
