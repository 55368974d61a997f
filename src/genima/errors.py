"""Errors that mean "bad input", reported by the CLI as one clear line and a non-zero exit."""

from __future__ import annotations


class GenimaError(Exception):
    """Base of errors caused by the user's data, files or settings (not bugs)."""

    exit_code = 1
