"""The bottom layer of every store: content hashes and atomic writes. Imports nothing of the
project, so the results store (`benchmark.store`), the artifact store (`benchmark.artifacts`) and
whatever else writes or hashes build on it without importing one another.

    content_hash({"kind": "skill-model", ...})    # a JSON value's address: 16 hex digits
    file_sha256(path)                             # a file's digest, read in blocks
    atomic_write_text(path, text)                 # a temp file beside it, fsync, rename

Every write goes to a temporary file in the target's folder (the rename is atomic within a
directory on POSIX filesystems, NFS included) with the mode `open()` would give a new file.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: the same value always gives the same text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def content_hash(value: Any, length: int = 16) -> str:
    """The first `length` hex digits of the sha256 of `canonical_json(value)`."""
    return hashlib.sha256(canonical_json(value).encode()).hexdigest()[:length]


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def current_umask() -> int:
    """This process's umask, read without changing it where the OS allows (Linux: /proc)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)  # elsewhere: set and restore (briefly process-wide)
    os.umask(mask)
    return mask


def temp_file_beside(path: Path) -> tuple[int, str]:
    """A temporary file beside `path` (same filesystem: the rename is atomic) whose mode is what
    `open()` would give a new file, 0o666 less the umask (mkstemp's own 0o600 would make every
    written file private whatever the umask).

    Returns:
        Its open file descriptor and its path (the caller closes the one and renames or removes
        the other).
    """
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~current_umask())
    except BaseException:
        os.close(fd)
        os.unlink(tmp)
        raise
    return fd, tmp


def atomic_write_with(path: Path, write: Callable[[BinaryIO], object]) -> None:
    """Write `path` atomically: `write(handle)` fills a temporary file beside it, which is
    synced and renamed over `path`; on any error the temporary file is removed and `path` is
    left as it was."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = temp_file_beside(path)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path: Path, data: bytes) -> None:
    atomic_write_with(path, lambda handle: handle.write(data))


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def write_json(path: Path, value: Any) -> None:
    """`value` as indented JSON with sorted keys, written atomically."""
    atomic_write_text(path, json.dumps(value, indent=2, sort_keys=True, default=str) + "\n")


def read_json(path: Path) -> Any:
    return json.loads(path.read_text())
