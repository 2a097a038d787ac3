"""``bislim6d show BOP_DIR``: draw a BOP dataset's ground truth on its images."""

from __future__ import annotations

from pathlib import Path

import click
import cv2
from tqdm import tqdm

from ..bop import BopDataset
from ..draw import colour, draw_axes, draw_box, draw_label, overlay_mask
from ..image import read_image
from ..keypoints import project
from ..results import prepare_output_dir, write_image_atomic
from .options import split_options


@click.command()
@click.argument("bop_dir", type=click.Path(path_type=Path))
@split_options
@click.option("--out", type=click.Path(path_type=Path), help="[default: runs/show/exp, exp2, ...]")
@click.option("--exist-ok", is_flag=True, help="Allow writing into a non-empty --out folder.")
@click.option("--masks/--no-masks", default=True, show_default=True,
              help="Overlay mask_visib/ masks when the dataset has them.")  # fmt: skip
@click.option("--limit", type=click.IntRange(1), help="Draw at most this many images.")
def show(bop_dir, split, split_file, out, exist_ok, masks, limit) -> None:
    """Draw each instance's projected 3D box, keypoints, axes, id and (optionally) mask."""
    dataset = BopDataset(bop_dir, split, split_file)
    out_dir = prepare_output_dir(out, exist_ok, project=Path("runs/show"))
    frames = dataset.frames[:limit] if limit else dataset.frames
    ids = sorted(dataset.objects)
    for frame in tqdm(frames, unit="img", desc="show"):
        image = read_image(frame.rgb_path)
        for gt in frame.gt:
            model = dataset.objects[gt.obj_id]
            bgr = colour(ids.index(gt.obj_id) if gt.obj_id in ids else gt.obj_id)
            mask_path = frame.mask_path(gt.inst)
            if masks and mask_path.is_file():
                overlay_mask(image, cv2.imread(str(mask_path), cv2.IMREAD_GRAYSCALE), bgr)
            keypoints = project(model.keypoints, gt.R, gt.t, frame.K)
            draw_box(image, keypoints, bgr)
            draw_axes(image, gt.R, gt.t, frame.K, 0.5 * float(model.box_size.min()))
            visible = "" if gt.visib_fract is None else f" {100 * gt.visib_fract:.0f}%"
            draw_label(image, f"obj {gt.obj_id}{visible}", keypoints.min(axis=0), bgr)
        write_image_atomic(out_dir / f"{frame.scene_id:06d}_{frame.im_id:06d}.jpg", image)
    click.echo(f"{len(frames)} images drawn into {out_dir}")
