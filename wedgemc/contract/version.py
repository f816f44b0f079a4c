"""The package version, at the bottom layer so that any module may record it (manifests, ``--version``)."""

from importlib import metadata

try:
    __version__ = metadata.version("wedgemc")
except metadata.PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.1.0"

__all__ = ["__version__"]
