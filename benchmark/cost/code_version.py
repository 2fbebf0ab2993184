"""What code a probe timed: a hash of the Python sources of the packages it ran, with the versions
of the libraries that do the numerical work, so that a cached rate goes stale when that code does.

A probe's cache key (`benchmark.cost.probe_cache`) carries `code_version(...)` of the packages that
decide its speed: the algorithm's own top-level package (`algorithms` for the built-ins, a plugin's
package for a plugin) and the tasks' package. Any edit of a file there (a comment too) re-probes:
probing is about a minute, a stale rate mispredicts every `--time-limit` launch after it.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import importlib.util
from pathlib import Path

LIBRARIES = ("torch", "numpy", "gymnasium", "mujoco", "robosuite", "metaworld")
"""The installed distributions whose versions are part of every code version (missing: None)."""

TASKS_PACKAGE = "benchmark.tasks"
"""The package of the built-in tasks (their envs, controllers and data collectors)."""


def top_level_package(module: str) -> str:
    """The top-level package a module belongs to ("algorithms.sac" -> "algorithms")."""
    return module.partition(".")[0]


@functools.cache
def package_sources_hash(package: str) -> str:
    """The sha256 of every `.py` file under a package's folder (paths relative to it, sorted).

    Args:
        package: an importable package (or a plain module: its one file) by its dotted name; it
            is located, not imported.

    Returns:
        16 hex digits; "unknown" where the package cannot be found.
    """
    spec = importlib.util.find_spec(package)
    if spec is None:
        return "unknown"
    if spec.submodule_search_locations:
        roots = [Path(location) for location in spec.submodule_search_locations]
        files = sorted((p.relative_to(root), p) for root in roots for p in root.rglob("*.py"))
    elif spec.origin:
        files = [(Path(Path(spec.origin).name), Path(spec.origin))]
    else:
        return "unknown"
    digest = hashlib.sha256()
    for relative, path in files:
        digest.update(str(relative).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


@functools.cache
def library_versions() -> dict[str, str | None]:
    """The installed version of each of `LIBRARIES` (None where it is not installed). Not
    `benchmark.provenance.package_versions`: that module imports torch, which computing a cache
    key must not (a dry-run's validation stays torch-free)."""
    versions: dict[str, str | None] = {}
    for name in LIBRARIES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def code_version(*packages: str) -> dict[str, object]:
    """The part of a probe's cache key that says what code it timed.

    Args:
        packages: the packages whose sources decide the probe's speed (dotted names; duplicates
            are ignored).

    Returns:
        {"sources": {package: hash}, "libraries": {name: version}}.
    """
    sources = {package: package_sources_hash(package) for package in sorted(set(packages))}
    return {"sources": sources, "libraries": library_versions()}
