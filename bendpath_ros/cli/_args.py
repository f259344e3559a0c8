"""Argument types shared by the ``bendpath`` subcommands."""

from __future__ import annotations

import argparse


def positive_int(text: str) -> int:
    """``argparse`` type of a count such as ``--jobs``: an integer of at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'{text} is not a positive integer')
    return value
