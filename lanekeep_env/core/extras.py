"""The error for code that needs an extra which is not installed."""

from __future__ import annotations

import importlib.util
from typing import Any


def missing(extra: str, what: str, error: ImportError) -> ImportError:
    """An ImportError naming the missing module and the extra that installs it."""
    return ImportError(
        f"{what} needs {error.name or 'a module that is missing'}: "
        f"pip install 'lanekeep-lag[{extra}]'"
    )


def pyplot(what: str) -> Any:
    """matplotlib's pyplot on the Agg backend (files, no window), or an ImportError saying that
    ``what`` needs the ``plot`` extra."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:
        raise missing("plot", what, error) from error
    return plt


def installed(*modules: str) -> bool:
    """Whether every one of ``modules`` can be imported, found without importing it."""
    return all(importlib.util.find_spec(module) is not None for module in modules)
