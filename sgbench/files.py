"""Writing files so that a kill at any moment leaves the old file or the new one, never half of one."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable


def write_atomic(path: str | Path, write: Callable[[Path], object]) -> None:
    """``write(tmp)`` writes the content to a temporary file beside ``path`` (``.<name>.tmp``), which then
    replaces ``path`` in one rename; the folder is made if missing."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    write(tmp)
    os.replace(tmp, path)


def write_folder_atomic(path: str | Path, write: Callable[[Path], object]) -> None:
    """``write(tmp)`` fills a temporary folder beside ``path`` (``.<name>.tmp``, emptied first: a
    kill's leftover), which then becomes ``path`` in one rename: ``path`` appears whole or not at
    all. ``path`` must not exist yet (a folder is not replaced)."""
    import shutil

    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path} exists already")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
