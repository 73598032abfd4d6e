"""The package version: ``phongref.__version__``, ``phongref --version`` and the report's footer read it here."""

__version__ = "0.1.0"
