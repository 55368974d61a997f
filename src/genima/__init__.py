"""Genima: Generative Image as Action Models."""

__version__ = "0.1.0"
