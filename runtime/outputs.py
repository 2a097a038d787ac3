"""A run's output folder: choosing and checking it, and naming what goes into it.

* ``prepare_output_dir``: the folder (``runs/NAME/exp``, ``exp2``, ... or ``--out``),
  refused when it holds files unless ``exist_ok``, and checked writable before any work.
* ``refuse_overlap``: an output folder may not be, contain or (where that matters) lie
  inside the folder the inputs are read from.
* ``remove_stale``: with ``exist_ok``, what an earlier predict run left that this run
  owns (its per-image JSON documents and results CSV) is removed, so no stale result
  survives beside the new ones.
* ``OutputNames``: every output path of a run is given out once (names equal but for
  case get ``~2``, ``~3``; names too long for the file system are shortened with a hash).
* ``assign_frame_ids``: unique (scene_id, im_id) pairs for the BOP results CSV.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
from pathlib import Path, PurePath

from .display import shown
from .errors import Bislim6dError
from .results import IN_PROGRESS_SUFFIX, check_writable, make_folder, write_error

RESULTS_CSV = "results_bop.csv"
JSON_FOLDER = "json"
_TEMPORARY = re.compile(r"^\.[0-9a-f]{8}" + re.escape(IN_PROGRESS_SUFFIX))
_DEFAULT_NAME_MAX = 255  # bytes per file name on common file systems


class OutputExistsError(Bislim6dError):
    """An output folder that already holds files, or that overlaps the inputs."""


class FrameIdError(Bislim6dError):
    """Two images that would get the same (scene_id, im_id)."""


def next_run_dir(project: Path, name: str = "exp") -> Path:
    """``project/name``, or ``name2``, ``name3``, ... : the first that is absent or empty."""
    for n in range(1, 100000):
        candidate = project / (name if n == 1 else f"{name}{n}")
        if not candidate.exists() or (candidate.is_dir() and not any(candidate.iterdir())):
            return candidate
    raise OutputExistsError(f"{shown(project)}: no free run folder name")


def _holds_files(folder: Path) -> bool:
    try:
        return any(folder.iterdir())
    except OSError as exc:
        raise write_error(folder, exc) from None


def prepare_output_dir(
    out: Path | None, exist_ok: bool, project: Path = Path("runs/predict")
) -> Path:
    """Create the output folder: ``out``, or the next free run folder under ``project``.

    An ``out`` that already holds files is refused unless ``exist_ok``. The folder is
    made and a file is created and removed in it, so that a folder that cannot be
    written (read-only, under a file, in /proc, ...) fails here, before any work.

    Raises:
        OutputExistsError: ``out`` is a file, or holds files and not ``exist_ok``.
        OutputWriteError: the folder cannot be made or written.
    """
    folder = next_run_dir(project) if out is None else Path(out)
    if folder.exists() and not folder.is_dir():
        raise OutputExistsError(f"{shown(folder)}: exists and is not a folder")
    if folder.is_dir() and _holds_files(folder) and not exist_ok:
        raise OutputExistsError(
            f"{shown(folder)}: output folder is not empty; choose another --out or pass --exist-ok"
        )
    make_folder(folder)
    check_writable(folder)
    return folder


def refuse_overlap(out: Path, inputs: Path, inside_ok: bool) -> None:
    """OutputExistsError when the output folder ``out`` is the input folder ``inputs`` or
    contains it, or (unless ``inside_ok``) lies inside it: the outputs would overwrite or
    mix with the inputs. Paths are compared after resolving links."""
    out_real, inputs_real = Path(out).resolve(), Path(inputs).resolve()
    if out_real == inputs_real:
        relation = "is"
    elif out_real in inputs_real.parents:
        relation = "contains"
    elif inputs_real in out_real.parents and not inside_ok:
        relation = "is inside"
    else:
        return
    raise OutputExistsError(
        f"output folder {shown(out)} {relation} the input folder {shown(inputs)}: the outputs "
        "would overwrite or mix with the inputs; choose an --out outside it"
    )


def _is_result_json(path: Path) -> bool:
    """Whether a file is a per-image JSON document written by predict."""
    try:
        document = json.loads(path.read_bytes())
    except (OSError, ValueError, RecursionError):
        return False
    return isinstance(document, dict) and {"image", "scene_id", "detections"} <= document.keys()


def _owned_files(folder: Path) -> list[Path]:
    """What an earlier predict run left that a new one owns: its per-image JSON documents
    under ``json/``, the results CSV (finished or in progress) and temporary files."""
    owned = [folder / RESULTS_CSV, folder / (RESULTS_CSV + IN_PROGRESS_SUFFIX)]
    owned += [folder / name for name in os.listdir(folder) if _TEMPORARY.match(name)]
    for parent, _, names in os.walk(folder / JSON_FOLDER):
        for name in names:
            path = Path(parent, name)
            if _TEMPORARY.match(name) or (name.endswith(".json") and _is_result_json(path)):
                owned.append(path)
    return [path for path in owned if path.is_file() or path.is_symlink()]


def remove_stale(folder: Path) -> int:
    """Remove what an earlier predict run left in ``folder`` that this run would write
    (see ``_owned_files``) and the folders under ``json/`` that this leaves empty; other
    files (annotated images, the user's own) are kept.

    Returns:
        How many files were removed.
    """
    owned = _owned_files(folder)
    remove_files(owned)
    for parent, _, _ in sorted(os.walk(folder / JSON_FOLDER), reverse=True):
        with contextlib.suppress(OSError):  # not empty: holds files this run does not own
            os.rmdir(parent)
    return len(owned)


def remove_files(paths: list[Path]) -> None:
    """Unlink each path; the first that cannot be removed is an OutputWriteError naming it."""
    for path in paths:
        try:
            path.unlink()
        except OSError as exc:
            raise write_error(path, exc) from None


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return _DEFAULT_NAME_MAX


def _fit(name: str, limit: int) -> str:
    """``name``, or when longer than ``limit`` bytes its start, ``~`` and a hash of it."""
    encoded = os.fsencode(name)
    if len(encoded) <= limit:
        return name
    suffix = os.fsencode(PurePath(name).suffix)[:16]
    digest = "~" + hashlib.sha1(encoded).hexdigest()[:8]
    start = encoded[: limit - len(suffix) - len(digest)].decode("utf-8", "ignore")
    return start + digest + os.fsdecode(suffix)


class OutputNames:
    """The output paths of one run, each given out once.

    Args:
        folder: the run folder that the paths are inside.
    """

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.limit = _name_max(folder)
        self.taken: set[str] = set()

    def claim(self, relative: str | PurePath) -> Path:
        """``folder / relative`` made unique in this run: a path already given out (equal
        but for case included) gets ``~2``, ``~3``, ... before its suffix."""
        relative = PurePath(relative)
        inner = relative.parts[1:] if relative.anchor else relative.parts  # never outside
        parts = [_fit("__" if part == ".." else part, self.limit) for part in inner]
        candidate, leaf, n = PurePath(*parts), PurePath(parts[-1]), 1
        while str(candidate).casefold() in self.taken:
            n += 1
            candidate = PurePath(*parts[:-1], _fit(f"{leaf.stem}~{n}{leaf.suffix}", self.limit))
        self.taken.add(str(candidate).casefold())
        return self.folder / candidate


def bop_ids(path: Path) -> tuple[int, int] | None:
    """(scene_id, im_id) of an image in BOP layout ``.../SCENE/rgb|gray/IMAGE.ext``, or None."""
    stem, parent = path.stem, path.parent
    if stem.isdigit() and parent.name in ("rgb", "gray") and parent.parent.name.isdigit():
        return int(parent.parent.name), int(stem)
    return None


def _folder_scenes(paths: list[Path], bop: list[tuple[int, int] | None]) -> dict[Path, int]:
    """Scene id of each folder of non-BOP images: 0, 1, ... after the largest BOP scene."""
    first = max((ids[0] for ids in bop if ids), default=-1) + 1
    folders = dict.fromkeys(p.parent for p, ids in zip(paths, bop, strict=True) if not ids)
    return {folder: first + i for i, folder in enumerate(folders)}


def _claim(
    owner: dict[tuple[int, int], Path], path: Path, ids: tuple[int, int] | None, scene: int
) -> tuple[int, int] | None:
    """The ids an image takes from its path if still free (recorded in ``owner``), else None;
    FrameIdError for a taken BOP-layout pair."""
    if ids is None and path.stem.isdigit():
        ids = (scene, int(path.stem))
        ids = None if ids in owner else ids
    elif ids in owner:
        raise FrameIdError(
            f"{shown(owner[ids])} and {shown(path)} are both scene {ids[0]} image {ids[1]} "
            "in BOP layout; results_bop.csv needs unique ids: predict them in separate runs"
        )
    if ids is not None:
        owner[ids] = path
    return ids


def assign_frame_ids(paths: list[Path]) -> dict[Path, tuple[int, int]]:
    """Unique (scene_id, im_id) for each image (``paths`` in the order ids are given out).

    BOP layout: both from the path. Other images: one scene per folder, numbered from 0
    (after the largest BOP scene when there are BOP images) in order of appearance; the
    image id is the file name when it is a number not yet used in that scene, else the
    next id after the largest one used in the scene.

    Raises:
        FrameIdError: two BOP-layout images with the same ids (two datasets' scenes,
            or one image under two suffixes), naming both.
    """
    bop = [bop_ids(p) for p in paths]
    scene_of = _folder_scenes(paths, bop)
    owner: dict[tuple[int, int], Path] = {}
    claimed = [
        _claim(owner, path, ids, scene_of.get(path.parent, -1))
        for path, ids in zip(paths, bop, strict=True)
    ]
    next_id: dict[int, int] = {}
    for scene, im_id in owner:
        next_id[scene] = max(next_id.get(scene, 0), im_id + 1)
    result = {}
    for path, ids in zip(paths, claimed, strict=True):
        if ids is None:
            scene = scene_of[path.parent]
            ids = (scene, next_id.get(scene, 0))
            next_id[scene] = ids[1] + 1
        result[path] = ids
    return result
