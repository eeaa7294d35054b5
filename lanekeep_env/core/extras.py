"""The error for code that needs an extra which is not installed."""

from __future__ import annotations


def missing(extra: str, what: str, error: ImportError) -> ImportError:
    """An ImportError naming the missing module and the extra that installs it."""
    return ImportError(
        f"{what} needs {error.name or 'a module that is missing'}: "
        f"pip install 'lanekeep-lag[{extra}]'"
    )
