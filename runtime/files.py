"""Listing the files of a folder or a glob: loop-safe, sorted, each real file once.

Symbolic links are followed, but a folder is entered at most once (by device and inode),
so link loops end; files reached under several names are kept under the first name in
sorted order. Hidden entries (names starting with ``.``) are left out, as ``glob`` does.
"""

from __future__ import annotations

import fnmatch
import glob
import os
from dataclasses import dataclass, field
from pathlib import Path

from .display import shown


@dataclass
class Listing:
    """What a listing found.

    Attributes:
        files: candidate files (links included, whatever they point to), sorted, one
            name per real file.
        skipped: ``"NAME: reason"`` lines for links not followed and repeated files.
        folders_left: sub-folders not entered (the listing was not recursive).
    """

    files: list[Path] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    folders_left: int = 0


def _folder_key(path: Path) -> tuple[int, int] | None:
    try:
        status = os.stat(path)
    except OSError:
        return None
    return status.st_dev, status.st_ino


def _walk(top: Path, recursive: bool, listing: Listing) -> list[Path]:
    """Non-folder entries under ``top`` (sub-folders too when ``recursive``).

    Raises:
        OSError: when ``top`` itself cannot be listed (a sub-folder that cannot is skipped).
    """
    found, pending, entered = [], [top], {_folder_key(top)}
    while pending:
        folder = pending.pop()
        try:
            entries = sorted(os.scandir(folder), key=lambda e: e.name)
        except OSError as exc:
            if folder == top:
                raise
            listing.skipped.append(f"{shown(folder)}: cannot list this folder ({exc.strerror})")
            continue
        for entry in entries:
            if entry.name.startswith("."):
                continue
            path = folder / entry.name
            try:
                is_folder = entry.is_dir()
            except OSError:
                is_folder = False
            if not is_folder:
                found.append(path)
            elif not recursive:
                listing.folders_left += 1
            else:
                key = _folder_key(path)
                if key in entered:
                    listing.skipped.append(f"{shown(path)}: folder already read (a link to it)")
                else:
                    entered.add(key)
                    pending.append(path)
    return found


def _matches(pattern: list[str], parts: list[str]) -> bool:
    """Whether path components match glob components (``**``: any number of folders)."""
    if not pattern:
        return not parts
    if pattern[0] == "**":
        return any(_matches(pattern[1:], parts[i:]) for i in range(len(parts) + 1))
    head = bool(parts) and fnmatch.fnmatchcase(parts[0], pattern[0])
    return head and _matches(pattern[1:], parts[1:])


def _recursive_glob(pattern: str, listing: Listing) -> list[Path]:
    """Files matching a pattern with ``**`` components, by a loop-safe walk of its base."""
    parts = Path(pattern).parts
    literal = next(i for i, part in enumerate(parts) if has_magic(part))
    base, rest = Path(*parts[:literal]) if literal else Path("."), list(parts[literal:])
    if not base.is_dir():
        return []
    return [
        p for p in _walk(base, True, listing) if _matches(rest, list(p.relative_to(base).parts))
    ]


def has_magic(text: str) -> bool:
    """Whether ``text`` holds glob wildcards (``*``, ``?`` or ``[``)."""
    return any(c in text for c in "*?[")


def _unique(paths: list[Path], listing: Listing) -> list[Path]:
    """Sorted paths, each real file once (the first name kept)."""
    first: dict[str, Path] = {}
    for path in sorted(paths):
        real = os.path.realpath(path)
        if real in first:
            listing.skipped.append(f"{shown(path)}: same file as {shown(first[real])}")
        else:
            first[real] = path
    return list(first.values())


def list_folder(folder: Path, recursive: bool) -> Listing:
    """The files of ``folder`` (and, if ``recursive``, of its sub-folders)."""
    listing = Listing()
    listing.files = _unique(_walk(folder, recursive, listing), listing)
    return listing


def list_glob(pattern: str, recursive: bool) -> Listing:
    """The files matching a glob pattern; ``**`` spans folders only when ``recursive``."""
    listing = Listing()
    if recursive and "**" in pattern:
        candidates = _recursive_glob(pattern, listing)
    else:
        candidates = [Path(p) for p in glob.glob(pattern) if not os.path.isdir(p)]
    listing.files = _unique(candidates, listing)
    return listing
