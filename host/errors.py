"""Exceptions that the command line reports as one line."""

from __future__ import annotations


class UserError(Exception):
    """A mistake in the user's input: reported as ``legswing COMMAND: <message>``."""
