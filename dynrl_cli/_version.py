"""The package's version, from its installed metadata: a leaf module any layer may import
(``from dynrl_cli._version import __version__``) without loading the package's front."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("dynrl")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"
