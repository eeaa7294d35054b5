"""Output files written whole or not at all, checked before any work, and read back with an
error that says why a file is not what it should be."""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


FILE_MODE = 0o666 & ~_umask()
"""The mode of an output file: what `open(path, "w")` would give it under this umask."""


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``path`` whole or not at all: a reader never finds it half-written."""
    write_files_atomic({path: text})


def write_files_atomic(texts: Mapping[Path, str]) -> None:
    """Write several files so that no file is ever half-written and the folder never holds one
    new file beside one old: each is written whole (and synced to disk) under a name of its own
    beside its place first; then the old ones are removed, and only then are the new ones moved
    in (a rename each, atomic). Between those steps a file is missing, never mixed; an interrupt
    there leaves ``.partial`` files and no outputs, and the next run writes them again. Two
    writers never share a partial file. What no pair of files can promise without a lock: a
    reader that opens one file, and the other after a write has happened in between, reads one
    of each; read the JSON, the record, where it matters."""
    partials: dict[Path, Path] = {}
    try:
        for path, text in texts.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            partials[path] = write_partial(path, text)
    except BaseException:
        for partial in partials.values():
            partial.unlink(missing_ok=True)
        raise
    if len(texts) > 1:
        for path in texts:
            path.unlink(missing_ok=True)
    for path, partial in partials.items():
        partial.replace(path)


def write_partial(path: Path, text: str) -> Path:
    """``text`` in a new file beside ``path``, named for this writer alone, synced to disk."""
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f"{path.name}.", suffix=".partial")
    try:
        os.chmod(name, FILE_MODE)  # mkstemp's 0600 is for secrets: outputs as open() makes them
        with os.fdopen(handle, "w", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
    except BaseException:  # an interrupt while writing leaves no partial file behind
        Path(name).unlink(missing_ok=True)
        raise
    return Path(name)


def save_figure_atomic(figure: Any, path: Path, **kwargs: Any) -> None:
    """matplotlib's ``figure.savefig(path, **kwargs)``, whole or not at all (the format from
    the suffix, as savefig takes it)."""
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f"{path.name}.", suffix=".partial")
    os.close(handle)
    os.chmod(name, FILE_MODE)
    figure.savefig(name, format=path.suffix.lstrip(".") or None, **kwargs)
    Path(name).replace(path)


def write_rows(
    rows: Sequence[Mapping[str, Any]], json_path: Path, csv_path: Path, indent: int = 1
) -> None:
    """``rows`` as a JSON list and as a CSV table (columns: the union over rows in order of
    appearance, blank where a row has none), written together by `write_files_atomic`."""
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


def check_out_folder(out: object, flag: str = "out") -> Path:
    """``out`` as a Path to a folder that can be made and written in, or an error naming
    ``flag`` (a TypeError for what is no path, a ValueError for a file or a place that cannot
    be written): checked before work whose results go there."""
    if not isinstance(out, (str, os.PathLike)):
        raise TypeError(f"{flag}={out!r}: must be a path to a folder")
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{flag}={str(folder)!r}: is a file, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise ValueError(f"{flag}={str(folder)!r}: cannot write there ({error})") from None
    return folder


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


def rendered(
    record: dict[str, Any],
    render: Callable[[dict[str, Any]], str],
    flag: str,
    path: Path,
    what: str,
) -> str:
    """``render(record)``, or a ValueError naming ``flag`` where the record's contents are not
    what ``render`` reads (its keys may be right and its rows not): before any output."""
    try:
        return render(record)
    except (TypeError, KeyError, ValueError, AttributeError, IndexError) as error:
        raise ValueError(f"{flag} {path}: not {what} ({type(error).__name__}: {error})") from None
