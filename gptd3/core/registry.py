"""A table of named entries of a few kinds: the shape of the controller and formation-method tables."""

from __future__ import annotations

from typing import Any


class Registry(dict):
    """Entries by name, in registration order; each entry has ``name`` and ``kind`` attributes.

    Args:
        what: What an entry is, for error messages (``controller family``, ``formation method``).
    """

    def __init__(self, what: str) -> None:
        super().__init__()
        self.what = what

    def register(self, entry: Any) -> Any:
        """Add an entry (names are unique); returns it."""
        if entry.name in self:
            raise ValueError(f"{self.what} {entry.name!r} is registered twice")
        self[entry.name] = entry
        return entry

    def of(self, *kinds: str) -> list:
        """The entries of the given kinds, in table order."""
        return [e for e in self.values() if e.kind in kinds]
