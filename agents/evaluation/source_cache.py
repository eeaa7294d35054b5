"""numba's disk cache for the fused loops, keyed by what they are compiled from.

A fused loop (`agents.evaluation.fused_kernel.kernel`) is a closure over the rules it is
built from, and numba keys its cache on the pickled closure, which holds compiled functions
whose pickles differ from process to process: it never hit, and every process compiled every
loop again (3 to 7 s each). Here the key is instead the loop's variant (its controller law,
filter, update rule, road knowledge and plant; each function by its code and the whole file it
is written in) and a hash of every Python file of ``lanekeep_env`` and ``agents.evaluation``,
so that a loop compiled once is loaded by every later process until one of those files
changes. numba adds the machine's CPU and features and its own version, and keeps the files
where it keeps any cache (``__pycache__`` beside ``fused_kernel.py``, or ``NUMBA_CACHE_DIR``).
``LANEKEEP_NO_CACHE=1`` compiles every loop afresh and writes nothing.
"""

from __future__ import annotations

import hashlib
import inspect
import marshal
import os
from functools import cache
from pathlib import Path
from typing import Any

import lanekeep_env

SOURCES = (Path(lanekeep_env.__file__).parent, Path(__file__).parent)
"""The folders whose Python files every fused loop is compiled from."""


def cached(dispatcher: Any, variant: tuple[Any, ...]) -> Any:
    """``dispatcher``, with numba's disk cache keyed by ``variant`` and the sources (unless
    ``LANEKEEP_NO_CACHE`` is set)."""
    if os.environ.get("LANEKEEP_NO_CACHE"):
        return dispatcher
    from numba.core.caching import FunctionCache

    key = (variant_key(variant), sources_hash())

    class VariantCache(FunctionCache):
        def _index_key(self, sig: Any, codegen: Any) -> Any:
            return (sig, codegen.magic_tuple(), key)

    dispatcher._cache = VariantCache(dispatcher.py_func)
    return dispatcher


def variant_key(variant: tuple[Any, ...]) -> str:
    """A hash of ``variant``: a function by its module, name, code and source file (a
    controller's law may change under one name, or a helper beside it), the rest by repr."""
    return hashlib.sha256(repr([_described(part) for part in variant]).encode()).hexdigest()


def _described(part: Any) -> Any:
    code = getattr(part, "__code__", None)
    if code is None:
        return repr(part)
    source = inspect.getsourcefile(part)
    text = Path(source).read_bytes() if source and Path(source).is_file() else b""
    return (
        part.__module__,
        part.__qualname__,
        hashlib.sha256(marshal.dumps(code)).hexdigest(),
        hashlib.sha256(text).hexdigest(),
    )


@cache
def sources_hash() -> str:
    """A hash of every Python file under `SOURCES`, names and contents, once a process."""
    digest = hashlib.sha256()
    for folder in SOURCES:
        for path in sorted(folder.rglob("*.py")):
            digest.update(str(path.relative_to(folder)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()
