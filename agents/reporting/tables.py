"""Tables and progress for the terminal (rich's): what the scripts print while they work."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any, TypeVar

from rich.console import Console
from rich.progress import track
from rich.table import Table
from rich.text import Text

T = TypeVar("T")
Column = tuple[str, Callable[[dict[str, Any]], Any]]
"""A table column: its title, and how to read the cell from a row."""


def print_table(rows: Sequence[dict[str, Any]], columns: Sequence[Column], title: str = "") -> None:
    """``rows`` as a table on stdout, one column per ``(title, read)``; a None cell prints "-"."""
    table = Table(title=title or None, show_edge=False, header_style="bold")
    for heading, _ in columns:
        table.add_column(Text(heading), justify="right")  # Text: "[...]" is not rich markup
    for row in rows:
        table.add_row(*(Text("-" if (v := read(row)) is None else str(v)) for _, read in columns))
    Console(width=max(100, len(columns) * 12)).print(table)


def progress(items: Iterable[T], description: str, total: int | None = None) -> Iterable[T]:
    """``items``, with a progress bar on stderr while they are consumed."""
    return track(items, description=description, total=total, console=Console(stderr=True))
