"""What a training run is called, and how its record files are written."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def run_name(task: str, filter: str, seed: int, intervention_penalty: float = 0.0,
             cost_limit: float | None = None, corrected_actions: bool = False,
             xi: float | None = None) -> str:  # fmt: skip
    """``<task>_<filter>[_xi<lag>][_c<penalty>][_d<cost limit>][_corrected]_s<seed>``: a run's
    folder and its TensorBoard run. Numbers keep six significant digits; ``agents.sweep``
    refuses a grid in which two trials would share a name."""
    parts = [task, filter]
    parts += [] if xi is None else [f"xi{xi:g}"]
    parts += [f"c{intervention_penalty:g}"] if intervention_penalty else []
    parts += [] if cost_limit is None else [f"d{cost_limit:g}"]
    parts += ["corrected"] if corrected_actions else []
    return "_".join([*parts, f"s{seed}"])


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
