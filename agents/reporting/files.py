"""Output files written whole or not at all, checked before any work, and read back with an
error that says why a file is not what it should be."""

from __future__ import annotations

import csv
import io
import json
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``path`` whole or not at all: a reader never finds it half-written."""
    write_files_atomic({path: text})


def write_files_atomic(texts: Mapping[Path, str]) -> None:
    """Write several files so that a reader never finds one half-written, nor one new beside
    one old: each is written whole beside its place first; then the old ones are removed, and
    only then are the new ones moved in (a rename each, atomic). A reader between those steps
    finds a file missing, never a mixed pair; an interrupt there leaves the ``.partial`` files
    and no outputs, and the next run writes them again."""
    partials = {path: path.with_name(path.name + ".partial") for path in texts}
    for path, text in texts.items():
        partials[path].write_text(text)
    if len(texts) > 1:
        for path in texts:
            path.unlink(missing_ok=True)
    for path, partial in partials.items():
        partial.replace(path)


def save_figure_atomic(figure: Any, path: Path, **kwargs: Any) -> None:
    """matplotlib's ``figure.savefig(path, **kwargs)``, whole or not at all (the format from
    the suffix, as savefig takes it)."""
    partial = path.with_name(path.name + ".partial")
    figure.savefig(partial, format=path.suffix.lstrip(".") or None, **kwargs)
    partial.replace(path)


def write_rows(
    rows: Sequence[Mapping[str, Any]], json_path: Path, csv_path: Path, indent: int = 1
) -> None:
    """``rows`` as a JSON list and as a CSV table (columns: the union over rows in order of
    appearance, blank where a row has none), written together by :func:`write_files_atomic`."""
    columns = list(dict.fromkeys(key for row in rows for key in row))
    table = io.StringIO(newline="")
    writer = csv.DictWriter(table, fieldnames=columns, lineterminator="\r\n")
    writer.writeheader()
    writer.writerows(rows)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    write_files_atomic(
        {json_path: json.dumps(rows, indent=indent) + "\n", csv_path: table.getvalue()}
    )


def check_writable(out: Path, flag: str = "--out") -> None:
    """A ValueError naming ``flag`` unless a file can be written in ``out``'s folder (which is
    created); a permission check would not do: root passes it, and writing can still fail."""
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out.parent):
            pass
    except OSError as error:
        raise ValueError(f"{flag} {str(out)!r}: cannot write there ({error})") from None


def check_out_file(out: Path, flag: str = "--out") -> None:
    """A ValueError naming ``flag`` unless ``out`` can be written as a file (not a folder)."""
    if out.is_dir():
        raise ValueError(f"{flag} {str(out)!r}: is a folder; give a file name")
    check_writable(out, flag)


def saved_record(path: Path, flag: str, keys: Sequence[str], what: str) -> dict[str, Any]:
    """The JSON object saved in ``path`` with ``keys``, or a ValueError naming ``flag`` and
    saying why it is not one (``what`` names what it should be)."""
    if not path.is_file():
        raise ValueError(f"{flag} {path}: no such file")
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"{flag} {path}: not JSON ({error})") from None
    if not isinstance(record, dict) or any(key not in record for key in keys):
        raise ValueError(f"{flag} {path}: not {what}")
    return record
