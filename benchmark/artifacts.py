"""Content-addressed artifacts (datasets, skill models): built once, verified on every use.

`store.get_or_build("datasets", key, build)` hashes `key` (everything that determines the artifact)
into `root/datasets/<hash>/`. The first caller builds it under a file lock, into a temporary folder
that is renamed into place, so parallel workers never build one twice and nobody sees half an
artifact. A manifest of each file's sha256 is written last; every later call checks it, so a
corrupt or truncated artifact raises `CorruptArtifact` instead of being used.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from filelock import FileLock

from benchmark.store import atomic_write_text, file_sha256

MANIFEST = "manifest.json"


class CorruptArtifact(RuntimeError):
    """An artifact's files do not match its manifest."""


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: the same value always gives the same text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def content_hash(value: Any, length: int = 16) -> str:
    return hashlib.sha256(canonical_json(value).encode()).hexdigest()[:length]


class ArtifactStore:
    """A folder of content-addressed artifacts."""

    def __init__(self, root: Path | str = "artifacts") -> None:
        self.root = Path(root)

    def path(self, kind: str, key: Mapping[str, Any]) -> Path:
        return self.root / kind / content_hash(key)

    def get_or_build(
        self, kind: str, key: Mapping[str, Any], build: Callable[[Path], None]
    ) -> Path:
        """The artifact's folder, building it with `build(tmp_dir)` if it does not exist yet."""
        final = self.path(kind, key)
        if (final / MANIFEST).exists():
            verify(final)
            return final
        final.parent.mkdir(parents=True, exist_ok=True)
        with FileLock(str(final) + ".lock"):
            if (final / MANIFEST).exists():  # another worker built it while we waited
                verify(final)
                return final
            if final.exists():  # a build killed after the rename but before its manifest
                shutil.rmtree(final)
            tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}-", dir=final.parent))
            try:
                build(tmp)
                (tmp / "key.json").write_text(canonical_json(dict(key)) + "\n")
                _write_manifest(tmp)
                tmp.rename(final)
            finally:
                if tmp.exists():
                    shutil.rmtree(tmp)
        return final


def _write_manifest(folder: Path) -> None:
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST)
    manifest = {str(p.relative_to(folder)): file_sha256(p) for p in files}
    atomic_write_text(folder / MANIFEST, json.dumps(manifest, indent=1, sort_keys=True) + "\n")


def verify(folder: Path) -> None:
    """Raise `CorruptArtifact` unless every file listed in the manifest has its recorded hash."""
    try:
        manifest = json.loads((folder / MANIFEST).read_text())
    except (OSError, ValueError) as error:
        raise CorruptArtifact(f"{folder}: unreadable manifest ({error})") from error
    for name, expected in manifest.items():
        path = folder / name
        if not path.is_file():
            raise CorruptArtifact(f"{folder}: {name} is missing; delete the folder to rebuild it")
        if file_sha256(path) != expected:
            raise CorruptArtifact(
                f"{folder}: {name} does not match its manifest hash; "
                "delete the folder to rebuild it"
            )
