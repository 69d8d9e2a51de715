"""Bag folders: the one-line error of a path that is not a bag or a damaged one, and the checks
made before a bag is read or a new one written."""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["BagError", "check_bag_folder", "check_new_bag", "damaged", "mcap_files"]


class BagError(ValueError):
    """A path that is not a bag (``exit_code`` 2: a wrong argument) or a damaged bag (1); the
    message is one line for the user."""

    def __init__(self, message: str, exit_code: int = 2) -> None:
        super().__init__(message)
        self.exit_code = exit_code


def check_bag_folder(folder: Path) -> None:
    """Raise :class:`BagError` unless ``folder`` looks like a bag with its metadata."""
    if not folder.exists():
        raise BagError(f"{folder}: no such bag folder")
    if not folder.is_dir():
        raise BagError(f"{folder}: not a bag folder (a bag is a folder with metadata.yaml and its storage file)")
    if not (folder / "metadata.yaml").is_file():
        if mcap_files(folder):
            raise BagError(f"{folder}: no metadata.yaml beside {mcap_files(folder)[0].name} (recorder killed?); "
                           f"rebuild it with: pkm bag reindex {folder}", exit_code=1)
        raise BagError(f"{folder}: not a bag (no metadata.yaml, no .mcap file)")


def damaged(folder: Path, exc: Exception) -> BagError:
    """The one-line error for a bag whose files do not read (truncated, overwritten)."""
    reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return BagError(f"{folder}: cannot read the bag ({reason}): truncated or damaged? "
                    f"recover what is complete with: pkm bag reindex {folder}", exit_code=1)


def mcap_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.glob("*.mcap") if p.is_file())


def check_new_bag(path: str | os.PathLike, what: str = "bag") -> Path:
    """``path`` as a Path if a new bag can be written there (rosbags writes only a folder that does
    not exist yet); ConfigError on one line otherwise, before anything starts (the old bag is untouched)."""
    from pkm_sim.errors import ConfigError

    p = Path(path)
    if p.exists() or p.is_symlink():
        if p.is_dir():
            held = ("already holds a bag" if (p / "metadata.yaml").exists() or any(p.glob("*.mcap"))
                    else "exists already")
        else:
            held = "is an existing file"
        raise ConfigError(f"{what} {str(p)!r} {held}; valid: a folder that does not exist yet "
                          "(a new bag is never written over an old one)")
    return p
