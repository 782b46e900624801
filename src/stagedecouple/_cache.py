"""A small bounded cache: a dict that drops its oldest entry when it is full.

The loop builders keep a few results that the next call often asks for again (the chunks of a
sweep meet the same shared blocks, plants and controllers again and again): the joined shared
blocks of :mod:`stagedecouple.loop.interconnect`, the sampled parts of
:func:`stagedecouple.loop.batch.closed_loops`, the step tester's controllers. Their keys are
bytes of arrays or frozen values, computed by the caller, and a result is kept only when the
caller says so (a key of many distinct stages is not worth keeping), so
:func:`functools.lru_cache`, which keys on a function's arguments, does not fit. The oldest
entry goes first (insertion order; a hit does not renew it).
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import Generic, TypeVar

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")

__all__ = ["BoundedCache"]


class BoundedCache(Generic[K, V]):
    """At most ``bound`` entries, keyed by value; the oldest goes when a new one comes.

    Parameters
    ----------
    bound : int
        The most entries kept (at least 1).

    Examples
    --------
    >>> c: BoundedCache[str, int] = BoundedCache(2)
    >>> c.put("a", 1), c.put("b", 2), c.put("c", 3)
    (1, 2, 3)
    >>> c.get("a"), c.get("c"), len(c)
    (None, 3, 2)
    """

    __slots__ = ("_entries", "bound")

    def __init__(self, bound: int) -> None:
        if bound < 1:
            raise ValueError(f"a bounded cache keeps at least one entry, got {bound}")
        self.bound = bound
        self._entries: dict[K, V] = {}

    def get(self, key: K) -> V | None:
        """The value kept for ``key``, or ``None``.

        A key that cannot be hashed raises :class:`TypeError`, as a dict's would.

        Parameters
        ----------
        key : hashable
            The key, compared by value.

        Examples
        --------
        >>> BoundedCache[str, int](1).get("a") is None
        True
        """
        return self._entries.get(key)

    def put(self, key: K, value: V) -> V:
        """Keep ``value`` for ``key`` (the oldest entry goes if the cache is full); ``value``.

        Parameters
        ----------
        key : hashable
            The key, compared by value.
        value : object
            What to keep.

        Examples
        --------
        >>> c = BoundedCache[int, str](1)
        >>> c.put(1, "one"), c.put(2, "two"), c.get(1), c.get(2)
        ('one', 'two', None, 'two')
        """
        if key not in self._entries and len(self._entries) >= self.bound:
            del self._entries[next(iter(self._entries))]
        self._entries[key] = value
        return value

    def clear(self) -> None:
        """Drop every entry.

        Examples
        --------
        >>> c = BoundedCache[int, int](2)
        >>> _ = c.put(1, 1); c.clear(); len(c)
        0
        """
        self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)
