"""A small named registry with entry-point discovery and did-you-mean suggestions.

Three registries use it: algorithms (`algorithms.registry`), tasks (`benchmark.tasks`) and data
families (`benchmark.datasets.families`). Entries come from this project's built-in modules,
imported on first use, and from the entry-point groups `benchmark.algorithms`, `benchmark.tasks`
and `benchmark.data_families` of installed packages: an entry point names a module
(or an object in it) whose import registers its entries. It knows nothing of what its entries are,
so it lives at the bottom of the algorithms package, which imports nothing from the harness.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata
import multiprocessing
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar("T")


@dataclass(frozen=True)
class PluginFailure:
    """An installed entry point whose import raised: named, with its error in one line."""

    group: str
    name: str
    value: str
    """What the entry point names (`module` or `module:object`)."""
    distribution: str
    """The installed distribution that declares it, with its version."""
    error: str

    def __str__(self) -> str:
        return (
            f"plugin {self.name!r} ({self.group} = {self.value!r}, from {self.distribution}) "
            f"failed to import: {self.error}"
        )


class UnknownNameError(KeyError):
    """A name that no registry entry (and no resolver) knows."""

    def __init__(
        self,
        kind: str,
        name: str,
        suggestions: list[str],
        plugin_failures: Sequence[PluginFailure] = (),
    ) -> None:
        self.kind = kind
        self.name = name
        self.suggestions = suggestions
        self.plugin_failures = list(plugin_failures)
        hint = f"; did you mean {', '.join(repr(s) for s in suggestions)}?" if suggestions else ""
        super().__init__(f"unknown {kind} {name!r}{hint}{self.plugin_note}")

    @property
    def plugin_note(self) -> str:
        """Which failed plugins may have provided the name ('' when none failed)."""
        if not self.plugin_failures:
            return ""
        named = [f for f in self.plugin_failures if f.name == self.name]
        if named:
            return f"; the {named[0]}"
        shown = "; ".join(str(f) for f in self.plugin_failures)
        return f"; it may come from a plugin that could not be loaded: {shown}"

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class Registry(Generic[T]):
    """Maps names to entries. Prefix resolvers build entries for open families (`gym/<env id>`).

    Looking a name up (`get`, `names`, `in`) first imports the `builtin_modules`, whose import
    registers the built-in entries, then the installed plugins (each once)."""

    def __init__(
        self, kind: str, entry_point_group: str, builtin_modules: Sequence[str] = ()
    ) -> None:
        self.kind = kind
        self.entry_point_group = entry_point_group
        self.builtin_modules = tuple(builtin_modules)
        self._builtins_loaded = False
        self._entries: dict[str, T] = {}
        self._resolvers: dict[str, Callable[[str], T | None]] = {}
        self._plugins_loaded = False
        self.plugin_failures: list[PluginFailure] = []
        """Entry points of the group whose import raised (each is reported once, on stderr)."""

    def add(self, name: str, entry: T) -> T:
        """Register `entry` under `name`; registering the same name twice is a bug."""
        if name in self._entries and self._entries[name] is not entry:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self._entries[name] = entry
        return entry

    def add_resolver(self, prefix: str, resolve: Callable[[str], T | None]) -> None:
        """Names starting with `prefix` that are not registered are built by `resolve(name)`."""
        self._resolvers[prefix] = resolve

    def load_builtins(self) -> None:
        """Import the built-in modules (once all imported: a failed import is retried, not
        hidden)."""
        if not self._builtins_loaded:
            for module in self.builtin_modules:
                importlib.import_module(module)
            self._builtins_loaded = True

    def load_plugins(self) -> None:
        """Import every installed entry point of this registry's group (once).

        A plugin whose import raises is recorded in `plugin_failures`, named on stderr (by the
        main process; pool workers stay quiet) and skipped: every other plugin still loads, and
        a name only the failed plugin would have given is unknown, with the failure attached."""
        if self._plugins_loaded:
            return
        self._plugins_loaded = True
        for ep in importlib.metadata.entry_points(group=self.entry_point_group):
            try:
                ep.load()  # importing the module runs its register decorators
            except (Exception, SystemExit) as error:
                failure = PluginFailure(
                    self.entry_point_group, ep.name, ep.value, _distribution(ep), _line(error)
                )
                self.plugin_failures.append(failure)
                if multiprocessing.parent_process() is None:
                    print(
                        f"warning: {failure}; its {self.kind}s are not available",
                        file=sys.stderr,
                    )

    def get(self, name: str) -> T:
        self.load_builtins()
        self.load_plugins()
        if name in self._entries:
            return self._entries[name]
        for prefix, resolve in self._resolvers.items():
            if name.startswith(prefix):
                entry = resolve(name)
                if entry is not None:
                    return self._entries.setdefault(name, entry)
        raise UnknownNameError(self.kind, name, self.suggest(name), self.plugin_failures)

    def suggest(self, name: str) -> list[str]:
        return close_names(name, self.names())

    def names(self) -> list[str]:
        self.load_builtins()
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


SUGGESTION_CUTOFF = 0.6
"""How alike a name must be to a misspelt one to be offered (difflib's ratio, 0..1)."""


def close_names(name: str, candidates: Sequence[str], n: int = 3) -> list[str]:
    """The candidates a misspelt `name` may have meant, closest first (at most `n`). Names are
    compared case aside and by their part after the last '/': a shared family prefix
    ('reskill/') alone makes no name close, and 'Pendulum' finds 'gym/Pendulum-v1'."""

    def tail(text: str) -> str:
        return text.lower().rpartition("/")[2]

    scored = [(difflib.SequenceMatcher(None, tail(name), tail(c)).ratio(), c) for c in candidates]
    scored.sort(key=lambda pair: -pair[0])  # stable: equal scores keep the candidates' order
    return [c for score, c in scored if score >= SUGGESTION_CUTOFF][:n]


def _distribution(ep: importlib.metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "an unknown distribution"
    return f"{dist.metadata['Name']} {dist.version}"


def _line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}" if text else type(error).__name__
