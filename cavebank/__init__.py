"""cavebank: CavePerception's simulation bank, inverse models and matching."""

__version__ = "0.1.0"
