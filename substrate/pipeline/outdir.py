"""The output folder: claimed by one build at a time, and always equal to its manifest.

A build takes an exclusive lock on the folder itself (``flock`` on its descriptor, no lock
file), so a second build into the same folder is refused while the first runs. Without
``--force`` a folder that holds anything is refused. With ``--force`` the previous build's
files are removed first (the manifest before the files it lists): those its manifest lists,
those named after a design built there (``<name>_*``, ``<name>.*``), and temporaries of an
interrupted write (``.*.part``). A file no build of this tool wrote is never removed: the
folder is refused instead, so that it can always hold exactly what its manifest lists.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from ..errors import OutputError, OutputExistsError
from ..io import TEMP_SUFFIX

__all__ = ["MANIFEST_NAME", "JOURNAL_NAME", "claim_out_dir"]

MANIFEST_NAME = "manifest.json"
#: names the design being built until its manifest is written (then removed)
JOURNAL_NAME = ".substrate-build.json"


def _listed(out_dir: Path) -> tuple[set[str], set[str]]:
    """(files the old manifest lists, design names built here) from manifest and journal."""
    files: set[str] = set()
    stems: set[str] = set()
    for name in (MANIFEST_NAME, JOURNAL_NAME):
        try:
            data = json.loads((out_dir / name).read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):
            continue
        if not isinstance(data, dict):
            continue
        arts = data.get("artifacts")
        if isinstance(arts, dict):
            files |= {a["path"] for a in arts.values()
                      if isinstance(a, dict) and isinstance(a.get("path"), str)}
        for key in ("design", "stem"):
            v = data.get(key)
            v = v.get("name") if isinstance(v, dict) else v
            if isinstance(v, str):
                stems.add(v)
    return files, stems


def _ours(name: str, files: set[str], stems: set[str]) -> bool:
    if name in files or name in (MANIFEST_NAME, JOURNAL_NAME):
        return True
    if name.startswith(".") and name.endswith(TEMP_SUFFIX):
        return True
    return any(name.startswith((f"{s}_", f"{s}.")) for s in stems)


def _clear(out_dir: Path, stem: str) -> None:
    """Remove a previous build's files, the manifest first; refuse anything else."""
    files, stems = _listed(out_dir)
    stems.add(stem)
    entries = sorted(p.name for p in out_dir.iterdir())
    foreign = [n for n in entries if not _ours(n, files, stems)]
    if foreign:
        more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
        shown = ", ".join(foreign[:3]) + more
        raise OutputExistsError(
            f"output folder {out_dir} holds files no build of this tool wrote ({shown}); "
            "--force replaces only a previous build: remove them or choose another folder")
    (out_dir / MANIFEST_NAME).unlink(missing_ok=True)
    for n in entries:
        p = out_dir / n
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink(missing_ok=True)


@contextlib.contextmanager
def claim_out_dir(out_dir: str | Path, *, force: bool, stem: str) -> Iterator[Path]:
    """Create or clear ``out_dir`` and hold it for one build of design ``stem``."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(out_dir, os.O_RDONLY | os.O_DIRECTORY)
    except FileExistsError:
        raise OutputError(f"{out_dir}: is not a folder") from None
    except OSError as e:
        raise OutputError(f"{out_dir}: cannot create the output folder "
                          f"({e.strerror or type(e).__name__})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise OutputError(f"output folder {out_dir} is being written by another build; "
                              "wait for it or choose another folder") from None
        if any(out_dir.iterdir()):
            if not force:
                raise OutputExistsError(
                    f"output folder {out_dir} is not empty; pass --force to overwrite it")
            _clear(out_dir, stem)
        (out_dir / JOURNAL_NAME).write_text(json.dumps({"stem": stem}) + "\n", encoding="utf-8")
        yield out_dir
        (out_dir / JOURNAL_NAME).unlink(missing_ok=True)
    finally:
        os.close(fd)
