"""A small named registry with entry-point discovery and did-you-mean suggestions.

Two registries use it: algorithms (`algorithms.registry`) and tasks (`benchmark.tasks`). Entries
come from decorators inside this project and from the entry-point groups `benchmark.algorithms` and
`benchmark.tasks` of installed packages: an entry point names a module (or an object in it) whose
import registers its entries.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata
from collections.abc import Callable, Iterator
from typing import Generic, TypeVar

T = TypeVar("T")


class UnknownNameError(KeyError):
    """A name that no registry entry (and no resolver) knows."""

    def __init__(self, kind: str, name: str, suggestions: list[str]) -> None:
        self.kind = kind
        self.name = name
        self.suggestions = suggestions
        hint = f"; did you mean {', '.join(repr(s) for s in suggestions)}?" if suggestions else ""
        super().__init__(f"unknown {kind} {name!r}{hint}")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class Registry(Generic[T]):
    """Maps names to entries. Prefix resolvers build entries for open families (`gym/<env id>`)."""

    def __init__(self, kind: str, entry_point_group: str) -> None:
        self.kind = kind
        self.entry_point_group = entry_point_group
        self._entries: dict[str, T] = {}
        self._resolvers: dict[str, Callable[[str], T | None]] = {}
        self._plugins_loaded = False

    def add(self, name: str, entry: T) -> T:
        """Register `entry` under `name`; registering the same name twice is a bug."""
        if name in self._entries and self._entries[name] is not entry:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self._entries[name] = entry
        return entry

    def add_resolver(self, prefix: str, resolve: Callable[[str], T | None]) -> None:
        """Names starting with `prefix` that are not registered are built by `resolve(name)`."""
        self._resolvers[prefix] = resolve

    def load_plugins(self) -> None:
        """Import every installed entry point of this registry's group (once)."""
        if self._plugins_loaded:
            return
        self._plugins_loaded = True
        for ep in importlib.metadata.entry_points(group=self.entry_point_group):
            ep.load()  # importing the module runs its register decorators

    def get(self, name: str) -> T:
        self.load_plugins()
        if name in self._entries:
            return self._entries[name]
        for prefix, resolve in self._resolvers.items():
            if name.startswith(prefix):
                entry = resolve(name)
                if entry is not None:
                    return self._entries.setdefault(name, entry)
        raise UnknownNameError(self.kind, name, self.suggest(name))

    def suggest(self, name: str) -> list[str]:
        return difflib.get_close_matches(name, self.names(), n=3, cutoff=0.5)

    def names(self) -> list[str]:
        self.load_plugins()
        return sorted(self._entries)

    def __contains__(self, name: object) -> bool:
        if not isinstance(name, str):
            return False
        try:
            self.get(name)
        except (UnknownNameError, ValueError):  # unknown, or a resolver refused the name
            return False
        return True

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())


def import_module(path: str) -> None:
    """Import a module by dotted path (used to register the built-in entries lazily)."""
    importlib.import_module(path)
