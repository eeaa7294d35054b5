"""Every ```python block of README.md and docs/**/*.md runs, so that an example cannot rot.

Each block runs on its own, in a fresh namespace, with the repository root as the working
directory. A block that needs an extra is skipped when the extra is missing, and only then:
either it imports one of the extras' packages itself (:data:`EXTRA_PACKAGES`), or the line just
above its fence says so, e.g. ``<!-- example needs: stable_baselines3 -->`` (for a block such
as ``agents.load(...)`` that imports stable-baselines3 only inside the project). Any other
import that fails is a failure. Examples are meant to be quick: no training, well under 10 s.
"""

from __future__ import annotations

import ast
import importlib.util
import re
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
FENCE = re.compile(r"^(?P<indent>[ \t]*)```python[^\n]*\n(?P<body>.*?)^(?P=indent)```", re.M | re.S)
NEEDS = re.compile(r"<!--\s*example needs:\s*(?P<modules>[\w., ]+?)\s*-->")
EXTRA_PACKAGES = {
    "stable_baselines3": "rl", "torch": "rl", "tensorboard": "rl", "tqdm": "rl",
    "highway_env": "render", "imageio": "render", "matplotlib": "plot", "numba": "fast",
    "ray": "sweep", "scipy": "test", "hypothesis": "test",
}  # fmt: skip
SLOW_S = 30.0  # a hard ceiling well above the ~10 s an example may take on a loaded machine


@dataclass(frozen=True)
class Example:
    page: Path
    line: int
    source: str
    needs: tuple[str, ...]

    @property
    def name(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def imported_packages(source: str) -> set[str]:
    """The top-level packages a block imports."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def examples() -> list[Example]:
    found = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for match in FENCE.finditer(text):
            indent = match["indent"]
            lines = match["body"].splitlines()
            source = "\n".join(x[len(indent) :] if x.startswith(indent) else x for x in lines)
            before = text[: match.start()].rstrip().rsplit("\n", 1)[-1]
            marked = NEEDS.search(before)
            declared = marked["modules"].replace(",", " ").split() if marked else []
            needs = {m for m in imported_packages(source) if m in EXTRA_PACKAGES}
            line = text.count("\n", 0, match.start()) + 1
            found.append(Example(page, line, source, tuple(sorted(needs | set(declared)))))
    return found


EXAMPLES = examples()


def test_the_pages_have_examples() -> None:
    assert any(e.page.name == "README.md" for e in EXAMPLES)
    assert len(EXAMPLES) >= 5


@pytest.mark.parametrize("example", EXAMPLES, ids=[e.name for e in EXAMPLES])
def test_example_runs(example: Example, monkeypatch: pytest.MonkeyPatch) -> None:
    missing = [m for m in example.needs if importlib.util.find_spec(m) is None]
    if missing:
        extras = sorted({EXTRA_PACKAGES.get(m, m) for m in missing})
        pytest.skip(f"needs {', '.join(missing)} (the {', '.join(extras)} extra)")
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    code = compile(example.source, example.name, "exec")
    start = time.perf_counter()
    exec(code, {"__name__": "__example__"})
    elapsed = time.perf_counter() - start
    assert elapsed < SLOW_S, f"{example.name} took {elapsed:.1f} s: examples must stay quick"
