"""The packages import downwards only, and no module imports itself round a circle: read from
the source (ast), so that a new import cannot slip an upward edge or a cycle in unseen."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("lanekeep_env", "wrappers", "agents")
LAYERS = (
    "lanekeep_env.core",
    "lanekeep_env.road",
    "lanekeep_env.model",
    "lanekeep_env.plant",
    "lanekeep_env.compiled",
    "lanekeep_env.envs",
    "lanekeep_env",
    "wrappers",
    "agents.controllers",
    "agents.reporting",
    "agents.rl",
    "agents.evaluation",
    "agents.experiments",
    "agents.figures",
    "agents",
)
"""Bottom to top: a module may import its own layer and those below it, never one above."""


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            found[module_name(path)] = path
    return found


def imports(path: Path, known: dict[str, Path]) -> set[str]:
    """The project's modules that ``path`` imports, anywhere in it (lazy imports too); ``from
    package import name`` counts as an import of ``package.name`` where that is a module."""
    edges = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            edges |= {alias.name for alias in node.names if alias.name in known}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                target = f"{node.module}.{alias.name}"
                if target in known:
                    edges.add(target)
                elif node.module in known:
                    edges.add(node.module)
    return edges


def layer(module: str) -> int:
    matches = [i for i, name in enumerate(LAYERS) if f"{module}.".startswith(f"{name}.")]
    assert matches, f"{module} belongs to no layer of LAYERS: add it there"
    return max(matches, key=lambda i: len(LAYERS[i]))


def graph() -> dict[str, set[str]]:
    known = modules()
    return {name: imports(path, known) - {name} for name, path in known.items()}


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for target in edges.get(node, ()):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(edges):
        if node not in index:
            visit(node)
    return found


def test_no_module_imports_round_a_circle():
    assert cycles(graph()) == []


def test_every_import_goes_down_the_layers():
    upward = [
        f"{source} -> {target}"
        for source, targets in graph().items()
        for target in sorted(targets)
        if layer(target) > layer(source) and target != "lanekeep_env.aliases"
    ]
    assert upward == []


def test_the_checks_see_a_circle_and_an_upward_import():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert layer("lanekeep_env.envs.env") > layer("lanekeep_env.model.design")
    assert layer("lanekeep_env.road.named") == layer("lanekeep_env.road")


def test_no_script_imports_another_and_no_test_reaches_into_scripts():
    scripts = {path.stem for path in (ROOT / "scripts").glob("*.py")}
    offenders = []
    for path in [*(ROOT / "scripts").glob("*.py"), *(ROOT / "tests").rglob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name.split(".")[0] for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module.split(".")[0]]
            offenders += [f"{path.relative_to(ROOT)} imports {n}" for n in names if n in scripts]
    assert offenders == []
