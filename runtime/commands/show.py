"""``bislim6d show BOP_DIR``: draw a BOP dataset's ground truth on its images."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from ..bop import BopDataset, Frame
from ..display import shown
from ..draw import colour, draw_axes, draw_box, draw_label, overlay_mask
from ..errors import ImageReadError
from ..image import read_image, read_mask
from ..keypoints import project
from ..outputs import next_run_dir, prepare_output_dir, refuse_overlap
from ..results import write_image_atomic
from ..signals import StopRequest, stop_on_signals
from .console import MAX_PIXELS_OPTION, count, list_problems, progress
from .options import split_options


@click.command()
@click.argument("bop_dir", type=click.Path(path_type=Path))
@split_options
@click.option("--out", type=click.Path(path_type=Path), help="[default: runs/show/exp, exp2, ...]")
@click.option("--exist-ok", is_flag=True, help="Allow writing into a non-empty --out folder.")
@click.option("--masks/--no-masks", default=True, show_default=True,
              help="Overlay mask_visib/ masks when the dataset has them.")  # fmt: skip
@click.option("--limit", type=click.IntRange(1), help="Draw at most this many images.")
@MAX_PIXELS_OPTION
def show(bop_dir, split, split_file, out, exist_ok, masks, limit, max_pixels) -> None:
    """Draw each instance's projected 3D box, keypoints, axes, id and (optionally) mask.

    Images that cannot be read are listed and the others drawn (exit code 1).
    """
    dataset = BopDataset(bop_dir, split, split_file)
    out_dir = next_run_dir(Path("runs/show")) if out is None else out
    refuse_overlap(out_dir, bop_dir, inside_ok=True)
    out_dir = prepare_output_dir(out_dir, exist_ok)
    frames = dataset.frames[:limit] if limit else dataset.frames
    drawing = _Drawing(dataset, masks, max_pixels)
    with stop_on_signals(f"the images drawn are in {shown(out_dir)}") as stop:
        drawn = drawing.run(frames, out_dir, stop)
        click.echo(f"{count(drawn, 'image')} drawn into {shown(out_dir)}")
        list_problems("Failed", drawing.failures)
    if drawing.failures:
        raise SystemExit(1)


class _Drawing:
    """Ground truth drawn frame by frame; unreadable images and masks are recorded."""

    def __init__(self, dataset: BopDataset, masks: bool, max_pixels: int) -> None:
        self.dataset, self.masks, self.max_pixels = dataset, masks, max_pixels
        self.ids = sorted(dataset.objects)
        self.failures: list[str] = []

    def run(self, frames: list[Frame], out_dir: Path, stop: StopRequest) -> int:
        """Draw ``frames`` into ``out_dir`` as SCENE_IMAGE.jpg; returns how many were drawn."""
        drawn = 0
        with progress(frames, "show") as bar:
            for frame in bar:
                if stop.requested:
                    break
                try:
                    image = read_image(frame.rgb_path, self.max_pixels)
                except ImageReadError as exc:
                    self.failures.append(str(exc))
                    continue
                self.draw(image, frame)
                write_image_atomic(out_dir / f"{frame.scene_id:06d}_{frame.im_id:06d}.jpg", image)
                drawn += 1
        return drawn

    def draw(self, image: np.ndarray, frame: Frame) -> None:
        """Draw a frame's instances on its (h, w, 3) BGR image, in place."""
        for gt in frame.gt:
            model = self.dataset.objects.get(gt.obj_id)
            if model is None:
                where = f"{shown(frame.rgb_path)}: object {gt.obj_id}"
                self.failures.append(f"{where} is not in models_info.json (not drawn)")
                continue
            bgr = colour(self.ids.index(gt.obj_id) if gt.obj_id in self.ids else gt.obj_id)
            mask_path = frame.mask_path(gt.inst)
            if self.masks and mask_path.is_file():
                try:
                    overlay_mask(image, read_mask(mask_path, self.max_pixels), bgr)
                except ImageReadError as exc:
                    self.failures.append(f"{exc} (mask; the image is drawn without it)")
            keypoints = project(model.keypoints, gt.R, gt.t, frame.K)
            draw_box(image, keypoints, bgr)
            draw_axes(image, gt.R, gt.t, frame.K, 0.5 * float(model.box_size.min()))
            visible = "" if gt.visib_fract is None else f" {100 * gt.visib_fract:.0f}%"
            draw_label(image, f"obj {gt.obj_id}{visible}", keypoints.min(axis=0), bgr)
