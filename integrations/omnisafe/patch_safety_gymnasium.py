"""Makes safety-gymnasium 1.0.0 import on Python 3.11, in place, where it is installed.

Its geom dataclasses give numpy arrays as field defaults (``color: np.array = COLOR['vase']``,
24 fields in 12 files). Python 3.11's dataclasses refuse any unhashable default, so
``import safety_gymnasium`` (and so ``import omnisafe``) fails. Each such default becomes
``field(default_factory=lambda: <the same expression>)``, so every instance still gets the
very object it got where the old default was accepted (Python 3.10): the patch changes what
3.11 refuses and nothing else. Running it again changes nothing.

    python integrations/omnisafe/patch_safety_gymnasium.py
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ARRAY_DEFAULT = re.compile(r"^(\s+\w+: np\.(?:array|ndarray) = )(?!field\()(.+)$", re.MULTILINE)
IMPORT = "from dataclasses import dataclass\n"


def patched(source: str) -> str:
    """``source`` with each array default of a field wrapped in a default factory."""
    source = ARRAY_DEFAULT.sub(r"\1field(default_factory=lambda: \2)", source)
    return source.replace(IMPORT, "from dataclasses import dataclass, field\n", 1)


def main() -> None:
    spec = importlib.util.find_spec("safety_gymnasium")
    if spec is None or spec.origin is None:
        raise SystemExit("safety_gymnasium is not installed in this environment")
    changed = 0
    for path in sorted(Path(spec.origin).parent.rglob("*.py")):
        source = path.read_text()
        if ARRAY_DEFAULT.search(source):
            path.write_text(patched(source))
            changed += 1
    print(f"patched {changed} files of safety_gymnasium")


if __name__ == "__main__":
    main()
