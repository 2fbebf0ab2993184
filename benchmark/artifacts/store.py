"""Content-addressed artifacts (datasets, skill models): built once, verified on every use.

`store.get_or_build("datasets", key, build)` hashes `key` (everything that determines the artifact)
into `root/datasets/<hash>/`. The first caller builds it under a file lock, into a temporary folder
that is renamed into place, so parallel workers never build one twice and nobody sees half an
artifact. A manifest of each file's sha256 is written last; every later call checks it, so a
corrupt or truncated artifact raises `CorruptArtifact` instead of being used.

An artifact folder is self-describing (its `key.json` hashes to its name, its manifest lists its
files), so it can be copied out of the store and back: `copy_artifact` copies one atomically and
verified (a results folder carries the skill models its runs used this way), and
`ArtifactStore.import_artifact` takes such a copy into a store that lacks it. The hash is
`benchmark.files.content_hash`.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from filelock import FileLock

from benchmark.files import (
    atomic_write_text,
    canonical_json,
    content_hash,
    current_umask,
    file_sha256,
)

MANIFEST = "manifest.json"
KEY = "key.json"


class CorruptArtifact(RuntimeError):
    """An artifact's files do not match its manifest."""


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

        def build_into_place() -> None:
            tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}-", dir=final.parent))
            try:
                build(tmp)
                (tmp / KEY).write_text(canonical_json(dict(key)) + "\n")
                _write_manifest(tmp)
                tmp.rename(final)
            finally:
                if tmp.exists():
                    shutil.rmtree(tmp)

        return _fill_once(final, build_into_place)

    def import_artifact(self, kind: str, source: Path) -> Path:
        """Copy an artifact built elsewhere (a results folder's copy) into the store, under the
        lock a build of it takes; nothing is copied if the store has it already.

        Args:
            kind: the store's folder for it ('skills').
            source: the artifact's folder, named by its hash, with its key.json and manifest.

        Returns:
            Its folder in the store (verified).

        Raises:
            CorruptArtifact: `source` does not match its manifest, or its key.json does not hash
                to its folder's name (it is not the artifact it is named for).
        """
        source = Path(source)
        final = self.root / kind / source.name
        if (final / MANIFEST).exists():
            verify(final)
            return final
        verify(source)
        try:
            key_hash = content_hash(json.loads((source / KEY).read_text()))
        except (OSError, ValueError) as error:
            raise CorruptArtifact(f"{source}: unreadable {KEY} ({error})") from error
        if key_hash != source.name:
            raise CorruptArtifact(
                f"{source}: its {KEY} hashes to {key_hash}, not to the folder's name: it is not "
                "the artifact it is named for"
            )
        return _fill_once(final, lambda: copy_artifact(source, final))


def _fill_once(final: Path, fill: Callable[[], object]) -> Path:
    """Fill an artifact's folder once across processes: under its lock, `fill()` writes it,
    unless another worker built or imported it while this one waited (then it is verified); a
    folder a killed fill left without its manifest is removed first.

    Args:
        final: the artifact's folder in the store.
        fill: writes the whole artifact, manifest last, to `final`.

    Returns:
        `final`.
    """
    final.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(final) + ".lock"):
        if (final / MANIFEST).exists():  # another worker built or imported it meanwhile
            verify(final)
            return final
        if final.exists():  # a fill killed after the rename but before its manifest
            shutil.rmtree(final)
        fill()
    return final


def copy_artifact(source: Path, destination: Path) -> Path:
    """Copy an artifact folder (the files its manifest lists, and the manifest) to `destination`
    atomically: into a temporary folder beside it, verified there, then renamed into place. If
    `destination` appears meanwhile (another process copied it), that one is kept.

    Args:
        source: the artifact's folder.
        destination: where the copy goes (it must not exist yet).

    Returns:
        `destination`.

    Raises:
        CorruptArtifact: `source` (or the copy) does not match its manifest.
    """
    source, destination = Path(source), Path(destination)
    verify(source)
    destination.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{destination.name}-", dir=destination.parent))
    try:
        tmp.chmod(0o777 & ~current_umask())  # what mkdir gives, not mkdtemp's private 0o700
        for name in [*read_manifest(source), MANIFEST]:
            (tmp / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(source / name, tmp / name)
        verify(tmp)
        try:
            tmp.rename(destination)
        except OSError:
            if not (destination / MANIFEST).exists():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return destination


def _write_manifest(folder: Path) -> None:
    files = sorted(p for p in folder.rglob("*") if p.is_file() and p.name != MANIFEST)
    manifest = {str(p.relative_to(folder)): file_sha256(p) for p in files}
    atomic_write_text(folder / MANIFEST, json.dumps(manifest, indent=1, sort_keys=True) + "\n")


def read_manifest(folder: Path) -> dict[str, str]:
    """An artifact's manifest: the sha256 of each of its files, by path within the folder.

    Raises:
        CorruptArtifact: the manifest is unreadable, or names a file outside the folder.
    """
    try:
        manifest = json.loads((Path(folder) / MANIFEST).read_text())
    except (OSError, ValueError) as error:
        raise CorruptArtifact(f"{folder}: unreadable manifest ({error})") from error
    if not isinstance(manifest, dict):
        raise CorruptArtifact(f"{folder}: its manifest is not a mapping of file to sha256")
    for name in manifest:
        if Path(name).is_absolute() or ".." in Path(name).parts:
            raise CorruptArtifact(f"{folder}: its manifest names {name!r}, outside the folder")
    return {str(name): str(digest) for name, digest in manifest.items()}


def verify(folder: Path) -> None:
    """Raise `CorruptArtifact` unless every file listed in the manifest has its recorded hash."""
    manifest = read_manifest(folder)
    for name, expected in manifest.items():
        path = folder / name
        if not path.is_file():
            raise CorruptArtifact(f"{folder}: {name} is missing; delete the folder to rebuild it")
        if file_sha256(path) != expected:
            raise CorruptArtifact(
                f"{folder}: {name} does not match its manifest hash; "
                "delete the folder to rebuild it"
            )
