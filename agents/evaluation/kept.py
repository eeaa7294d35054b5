"""A store of arrays kept between cells, bounded in bytes: what a map's cells share."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class Kept(dict[Any, Any]):
    """A dict that, after each `keep`, drops its oldest entries while their ``size`` (bytes)
    adds up to more than ``limit``; the newest always stays, however big."""

    def __init__(self, limit: int, size: Callable[[Any], int]) -> None:
        super().__init__()
        self.limit, self.size = limit, size

    def keep(self, key: Any, value: Any) -> Any:
        """Store ``value`` under ``key`` as the newest entry, and return it."""
        self.pop(key, None)
        self[key] = value
        while len(self) > 1 and sum(self.size(v) for v in self.values()) > self.limit:
            del self[next(iter(self))]  # the oldest first
        return value
