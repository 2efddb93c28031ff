"""Atomic file writes: a crash or a full disk never leaves a half-written result."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# Read once, at import: reading it means setting it for a moment, which would
# race with the threads that write checkpoints (policy_io.save_trained) and
# could leave files they create in that moment world-writable.
_UMASK = _read_umask()


def atomic_write(path, write: Callable[[str], None]) -> None:
    """Call ``write(tmp_path)``, fsync, then rename over ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.resolve().parent)
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_UMASK)   # mkstemp makes it owner-only; results are for sharing
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _is_temporary(p: Path) -> bool:
    return p.is_file() and p.name.startswith(".") and p.name.endswith(".tmp")


def unused_dir(path) -> bool:
    """Whether ``path`` is absent or holds nothing but the temporaries of
    atomic writes that a kill cut short (a run killed while it was being made
    is not yet a run)."""
    path = Path(path)
    return not path.is_dir() or all(_is_temporary(p) for p in path.iterdir())


def claim_unused_dir(path) -> bool:
    """Create ``path`` where :func:`unused_dir`, removing those temporaries;
    False (and nothing done) where it holds anything else."""
    path = Path(path)
    if not unused_dir(path):
        return False
    path.mkdir(parents=True, exist_ok=True)
    for p in path.iterdir():
        p.unlink()
    return True


def atomic_write_text(path, text: str) -> None:
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def save_figure(fig, path) -> None:
    """Write a matplotlib figure as a PNG, atomically, and close it."""
    import matplotlib.pyplot as plt

    try:
        atomic_write(Path(path), lambda tmp: fig.savefig(tmp, format="png"))
    finally:
        plt.close(fig)


def staging_dir(parent, name: str) -> Path:
    """A fresh hidden folder in ``parent`` to build ``name`` in before renaming
    it into place, with the permissions a plain mkdir would give."""
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=parent))
    os.chmod(tmp, 0o777 & ~_UMASK)
    return tmp


def move_into_place(built, dest) -> None:
    """Rename the folder ``built`` to ``dest``, replacing any folder there, so
    that ``dest`` is always whole: an old one is moved aside first and removed
    after."""
    built, dest = Path(built), Path(dest)
    old = None
    if dest.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{dest.name}.old.", dir=dest.parent))
        os.replace(dest, old / "x")
    os.replace(built, dest)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
