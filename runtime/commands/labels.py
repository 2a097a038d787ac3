"""``bislim6d labels BOP_DIR OUT``: YOLO6D-format labels from a BOP dataset's poses."""

from __future__ import annotations

from pathlib import Path

import click

from ..bop import BopDataset, Frame
from ..display import shown
from ..errors import ImageReadError
from ..image import read_image
from ..keypoints import project
from ..labels import Label, write_labels
from ..outputs import prepare_output_dir, refuse_overlap, remove_files
from ..results import write_text_atomic
from ..signals import StopRequest, stop_on_signals
from .console import MAX_PIXELS_OPTION, count, list_problems, progress
from .options import split_options


@click.command()
@click.argument("bop_dir", type=click.Path(path_type=Path))
@click.argument("out", type=click.Path(path_type=Path))
@split_options
@click.option("--exist-ok", is_flag=True, help="Allow writing into a non-empty OUT folder.")
@MAX_PIXELS_OPTION
def labels(bop_dir, out, split, split_file, exist_ok, max_pixels) -> None:
    """Write OUT/SCENE/IMAGE.txt, one line per instance (class x0 y0 ... x8 y8 x_range y_range).

    Classes are the dataset's object ids in increasing order, listed in OUT/classes.txt
    (line i: obj_id of class i). Images that cannot be read get no label file; they are
    listed and the others labelled (exit code 1).
    """
    dataset = BopDataset(bop_dir, split, split_file)
    refuse_overlap(out, bop_dir, inside_ok=True)
    out_dir = prepare_output_dir(out, exist_ok)
    if exist_ok:
        _remove_earlier_labels(out_dir)
    obj_ids = sorted(dataset.objects)
    write_text_atomic(out_dir / "classes.txt", "".join(f"{o}\n" for o in obj_ids))
    labelling = _Labelling(dataset, obj_ids, max_pixels)
    with stop_on_signals(f"the label files written are in {shown(out_dir)}") as stop:
        images = labelling.run(out_dir, stop)
        click.echo(
            f"{count(labelling.count, 'label')} for {count(images, 'image')} written to "
            f"{shown(out_dir)}"
        )
        list_problems("Failed", labelling.failures)
    if labelling.failures:
        raise SystemExit(1)


_LABEL_FILES = "/".join(["[0-9]" * 6, "[0-9]" * 6 + ".txt"])  # SCENE/IMAGE.txt, as written


def _remove_earlier_labels(out_dir: Path) -> None:
    """Remove the label files an earlier run left in ``out_dir`` (the SCENE/IMAGE.txt layout
    this run writes): one of a frame this run does not label would pass for its label."""
    earlier = [p for p in out_dir.glob(_LABEL_FILES) if p.is_file() or p.is_symlink()]
    remove_files(earlier)
    if earlier:
        click.echo(
            f"--exist-ok: removed {count(len(earlier), 'label file')} of an earlier run from "
            f"{shown(out_dir)}; its other files are kept",
            err=True,
        )


class _Labelling:
    """Label files written frame by frame; unreadable images are recorded."""

    def __init__(self, dataset: BopDataset, obj_ids: list[int], max_pixels: int) -> None:
        self.dataset, self.obj_ids, self.max_pixels = dataset, obj_ids, max_pixels
        self.failures: list[str] = []
        self.count = 0

    def run(self, out_dir: Path, stop: StopRequest) -> int:
        """Write OUT/SCENE/IMAGE.txt per frame; returns how many images got a label file."""
        done = 0
        with progress(self.dataset.frames, "labels") as bar:
            for frame in bar:
                if stop.requested:
                    break
                try:
                    h, w = read_image(frame.rgb_path, self.max_pixels).shape[:2]
                except ImageReadError as exc:
                    self.failures.append(str(exc))
                    continue
                frame_labels = self.frame_labels(frame)
                path = out_dir / f"{frame.scene_id:06d}" / f"{frame.im_id:06d}.txt"
                write_labels(path, frame_labels, (h, w))
                self.count += len(frame_labels)
                done += 1
        return done

    def frame_labels(self, frame: Frame) -> list[Label]:
        """One label per instance whose object is in the dataset's models."""
        found = []
        for gt in frame.gt:
            if gt.obj_id not in self.dataset.objects:
                where = f"{shown(frame.rgb_path)}: object {gt.obj_id}"
                self.failures.append(f"{where} is not in models_info.json (not labelled)")
                continue
            keypoints = self.dataset.objects[gt.obj_id].keypoints
            found.append(
                Label(self.obj_ids.index(gt.obj_id), project(keypoints, gt.R, gt.t, frame.K))
            )
        return found
