"""numba's disk cache for the fused loops, keyed by what they are compiled from.

A fused loop (`agents.evaluation.fused_kernel.kernel`) is a closure over the rules it is
built from, and numba keys its cache on the pickled closure, which holds compiled functions
whose pickles differ from process to process: it never hit, and every process compiled every
loop again (3 to 7 s each). Here the key is instead the loop's variant (its controller law,
filter, update rule, road knowledge and plant; each function by its code and the whole file it
is written in) and a hash of every Python file of the packages ``lanekeep_env`` and ``agents``,
taken when this module is imported, so that a loop compiled once is loaded by every later
process until one of those files changes. Each variant has an index file of its own, so that
processes saving different variants at once cannot cross their entries. numba adds the
machine's CPU and features and its own version, and keeps the files where it keeps any cache
(``__pycache__`` beside ``fused_kernel.py``, ``NUMBA_CACHE_DIR``, or the user's cache folder).

A loop is saved only if the sources still hash as they did at import: a file edited while a
process ran (a developer's) would otherwise have its loops saved under the new sources' key and
loaded by every later process with the wrong code (it happened once, during this project's own
development: two fused cells then disagreed with numpy until the cache was cleared).

Two loops loaded side by side must not share a function's name: numba names each compiled
function `qualname$N` with a counter of the process, and a loop brings the names of the process
that compiled it; `lanekeep_env.compiled` starts the counter at a random offset in every process
(before it, a fused LCCBF cell loaded beside the unfiltered one returned the unfiltered car's
statistics), and `NAMES` keys out the loops saved before.

Not cached, compiled in each process as before: a variant with a function that captures values
(a closure, default arguments) or is written outside those packages, whose code alone does not
say what it computes; and any loop where no cache folder can be written.
``LANEKEEP_NO_CACHE=1`` turns the cache off.
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import os
from pathlib import Path
from typing import Any

import lanekeep_env

SOURCES = (Path(lanekeep_env.__file__).parent, Path(__file__).parents[1])  # and `agents`
"""The packages whose Python files the fused loops and the project's controllers are in."""


def cached(dispatcher: Any, variant: tuple[Any, ...]) -> Any:
    """``dispatcher``, with numba's disk cache keyed by ``variant`` and the sources, where the
    variant can be keyed and a cache folder written (see the module docstring)."""
    key = variant_key(variant)
    if key is None or os.environ.get("LANEKEEP_NO_CACHE"):
        return dispatcher
    from numba.core.caching import FunctionCache, IndexDataCacheFile

    full_key, tag = (key, SOURCES_HASH, NAMES), key[:20]

    class VariantCache(FunctionCache):
        def __init__(self, py_func: Any) -> None:
            super().__init__(py_func)
            self._cache_file = IndexDataCacheFile(  # an index of the variant's own
                cache_path=self._cache_path,
                filename_base=f"{self._impl.filename_base}-{tag}",
                source_stamp=self._impl.locator.get_source_stamp(),
            )

        def _index_key(self, sig: Any, codegen: Any) -> Any:
            return (sig, codegen.magic_tuple(), full_key)

        def save_overload(self, sig: Any, data: Any) -> None:
            if sources_hash() == SOURCES_HASH:  # else edited since import: what ran is not them
                super().save_overload(sig, data)

    with contextlib.suppress(RuntimeError, OSError):  # no folder to write: compile, as before
        dispatcher._cache = VariantCache(dispatcher.py_func)
    return dispatcher


def variant_key(variant: tuple[Any, ...]) -> str | None:
    """A hash of ``variant``: a function by its module, name, code and source file, the rest
    by repr; None where a function's code does not say all it computes (see the module
    docstring)."""
    described = [_described(part) for part in variant]
    if any(part is None for part in described):
        return None
    return hashlib.sha256(repr(described).encode()).hexdigest()


def _described(part: Any) -> Any:
    code = getattr(part, "__code__", None)
    if code is None:
        return repr(part)
    source = inspect.getsourcefile(part)
    inside = source is not None and any(Path(source).is_relative_to(f) for f in SOURCES)
    if part.__closure__ or part.__defaults__ or part.__kwdefaults__ or not inside:
        return None
    # Its place and bytecode, not `marshal.dumps(code)`: marshal writes an object shared by
    # reference differently as its reference count differs, so that key changed from process
    # to process for some laws (`switching`), and their loops were compiled every time.
    return (
        part.__module__,
        part.__qualname__,
        code.co_firstlineno,
        hashlib.sha256(code.co_code).hexdigest(),
        hashlib.sha256(Path(str(source)).read_bytes()).hexdigest(),
    )


def sources_hash(folders: tuple[Path, ...] = SOURCES) -> str:
    """A hash of every Python file under ``folders``, names and contents."""
    digest = hashlib.sha256()
    for folder in folders:
        for path in sorted(folder.rglob("*.py")):
            digest.update(str(path.relative_to(folder)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


NAMES = "names apart"
"""Loops saved before `lanekeep_env.compiled` kept each process's function names apart could
be linked to another loop's code when loaded beside it: this tag keys them out."""
SOURCES_HASH = sources_hash()
"""The sources as they were imported: a file edited later is not what this process runs."""
