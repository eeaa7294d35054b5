"""Many random generators drawn from at once: each car of a vector env has its own.

A vector env gives car ``i`` the generator that a single env seeded ``seed + i`` has, so that
it equals a loop of single envs. Drawing from 10,000 generators is one Python call each; where
numba (the ``fast`` extra) is installed, `Generators` reads each generator's bit generator
through its C interface (``bit_generator.ctypes``, numpy's own interface for compiled code) in
one compiled loop instead, with the same numbers, and leaves each generator where its own
``random`` would (`docs/benchmarks.md`, "Resets", measures what it buys).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lanekeep_env.core import extras

COMPILED_FROM = 1000
"""Generators from which `Generators` draws in compiled code: for fewer, numba's import and
one compile (about 0.4 s, once a process) cost more than the calls they save."""


class Generators:
    """The generators ``rngs``, kept alive here while drawn from (the compiled path holds
    their addresses). Not thread-safe, as a vector env is not: the compiled path takes no
    generator's lock."""

    def __init__(self, rngs: Sequence[np.random.Generator]) -> None:
        self.rngs = tuple(rngs)  # a tuple: a generator replaced would leave its address behind
        self._addresses, self._kernel = _compiled_access(self.rngs)

    def __getstate__(self) -> dict[str, Any]:
        """The generators alone: a copy or an unpickled one reads its own (addresses and
        compiled code are this process's)."""
        return {"rngs": self.rngs}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["rngs"])  # type: ignore[misc]

    def __len__(self) -> int:
        return len(self.rngs)

    def random(self, rows: NDArray[np.intp], size: int) -> NDArray[np.float64]:
        """``rngs[i].random(size)`` for each ``i`` of ``rows``, as ``(len(rows), size)``."""
        out = np.empty((len(rows), size))
        if self._kernel is not None:
            self._kernel(self._addresses[rows], out)
        else:
            for k, i in enumerate(rows.tolist()):
                out[k] = self.rngs[i].random(size)
        return out


NUMPYS_OWN = (np.random.PCG64, np.random.PCG64DXSM, np.random.MT19937, np.random.Philox)
"""The bit generators whose ``next_double`` is one C function for the type (numpy's own; a
user-defined one may set it per instance), the only ones read in compiled code."""


def _compiled_access(rngs: tuple[np.random.Generator, ...]) -> tuple[Any, Any]:
    """The state addresses of ``rngs`` and the compiled loop that draws from them, or
    ``(None, None)`` where that does not pay or cannot be done (fewer than `COMPILED_FROM`,
    no numba, more than one kind of bit generator, or one not of `NUMPYS_OWN`)."""
    kinds = {type(rng.bit_generator) for rng in rngs}
    own = len(kinds) == 1 and next(iter(kinds)) in NUMPYS_OWN
    if len(rngs) < COMPILED_FROM or not own or not extras.installed("numba"):
        return None, None
    interfaces = [rng.bit_generator.ctypes for rng in rngs]
    addresses = np.array([c.state_address for c in interfaces], dtype=np.uintp)
    return addresses, _kernel(kinds.pop())


@cache
def _kernel(kind: type) -> Any:
    """The compiled draw for bit generators of type ``kind``: its ``next_double``, which every
    generator of the type shares, called ``size`` times for each state address in turn."""
    import numba

    next_double = kind().ctypes.next_double  # a C function of the type, not of an instance

    @numba.njit(cache=False)
    def draw(addresses: Any, out: Any) -> None:
        for k in range(out.shape[0]):
            for j in range(out.shape[1]):
                out[k, j] = next_double(addresses[k])

    return draw
