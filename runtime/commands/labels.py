"""``bislim6d labels BOP_DIR OUT``: YOLO6D-format labels from a BOP dataset's poses."""

from __future__ import annotations

from pathlib import Path

import click
from tqdm import tqdm

from ..bop import BopDataset
from ..image import read_image
from ..keypoints import project
from ..labels import Label, write_labels
from ..results import prepare_output_dir, write_text_atomic
from .options import split_options


@click.command()
@click.argument("bop_dir", type=click.Path(path_type=Path))
@click.argument("out", type=click.Path(path_type=Path))
@split_options
@click.option("--exist-ok", is_flag=True, help="Allow writing into a non-empty OUT folder.")
def labels(bop_dir, out, split, split_file, exist_ok) -> None:
    """Write OUT/SCENE/IMAGE.txt, one line per instance (class x0 y0 ... x8 y8 x_range y_range).

    Classes are the dataset's object ids in increasing order, listed in OUT/classes.txt
    (line i: obj_id of class i).
    """
    dataset = BopDataset(bop_dir, split, split_file)
    out_dir = prepare_output_dir(out, exist_ok)
    obj_ids = sorted(dataset.objects)
    write_text_atomic(out_dir / "classes.txt", "".join(f"{o}\n" for o in obj_ids))
    count = 0
    for frame in tqdm(dataset.frames, unit="img", desc="labels"):
        h, w = read_image(frame.rgb_path).shape[:2]
        frame_labels = [
            Label(
                obj_ids.index(g.obj_id),
                project(dataset.objects[g.obj_id].keypoints, g.R, g.t, frame.K),
            )
            for g in frame.gt
        ]
        folder = out_dir / f"{frame.scene_id:06d}"
        folder.mkdir(exist_ok=True)
        write_labels(folder / f"{frame.im_id:06d}.txt", frame_labels, (h, w))
        count += len(frame_labels)
    click.echo(f"{count} labels for {len(dataset.frames)} images written to {out_dir}")
