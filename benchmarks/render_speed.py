"""Render speed of ``bislim6d synth`` with the LM-O meshes at 640x480 (the real pipeline).

Renders N images with the full pipeline (scene sampling, shadow map, rasterising, masks,
compositing, camera effects, JPEG encoding, writing) into a temporary folder, per scene
mode and worker count, and writes ``benchmarks/results/render_speed.{md,json}``. It also
times the stages of one process. The machine's load average is recorded because other
jobs share its 2 cores.

Usage: python benchmarks/render_speed.py [--n 400] [--workers 1 2] [--scenes tabletop float]
       [--lmo DIR] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import SHARED, add_results_option, write_results

from bislim6d.export.synth.annotate import instance_masks
from bislim6d.export.synth.backgrounds import find_backgrounds
from bislim6d.export.synth.compositing import composite
from bislim6d.export.synth.objects import load_objects
from bislim6d.export.synth.pipeline import ImageRenderer, SynthJob, render_dataset
from bislim6d.export.synth.scene import SceneConfig
from bislim6d.export.synth.tabletop import TabletopConfig
from bislim6d.export.synth.writer import Layout
from bislim6d.runtime.bop import read_camera_json

#: The CLI's default settings of each scene mode for the 8 LM-O objects.
SCENES = {"tabletop": TabletopConfig(objects_per_image=(1, 8)), "float": SceneConfig()}


def make_job(lmo: Path, out: Path, scene: str) -> SynthJob:
    K = read_camera_json(lmo / "camera.json")
    backgrounds = tuple(str(p) for p in find_backgrounds(SHARED / "data" / "backgrounds"))
    layout = Layout(out, "train_pbr", 1000, "jpg")
    return SynthJob(K.tolist(), (640, 480), 0, SCENES[scene], backgrounds, layout)


def cpu_seconds() -> float:
    """User + system CPU time of this process and its finished children."""
    own, children = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def time_pipeline(
    job_dir: Path, lmo: Path, objects, n: int, workers: int, scene: str
) -> dict[str, float]:
    """Wall seconds, images/s and CPU seconds per image of one full render of n images."""
    job = make_job(lmo, job_dir, scene)
    start, cpu = time.perf_counter(), cpu_seconds()
    render_dataset(job, objects, n, workers, progress=False)
    seconds = time.perf_counter() - start
    cpu_per_image = (cpu_seconds() - cpu) / n
    return {"seconds": seconds, "images_per_s": n / seconds, "cpu_s_per_image": cpu_per_image}


def time_stages(lmo: Path, objects, n: int, out: Path, scene: str) -> dict[str, float]:
    """Mean ms per image of each stage, in one process."""
    worker = ImageRenderer(make_job(lmo, out, scene), objects)
    totals = dict.fromkeys(["scene", "render", "masks", "composite", "write"], 0.0)
    for index in range(n):
        rng = np.random.default_rng([0, index])
        t0 = time.perf_counter()
        placed, light, background = worker.compose(rng)
        t1 = time.perf_counter()
        render, labels, coverage = worker.renderer.render(worker.K, [p.item for p in placed], light)
        t2 = time.perf_counter()
        masks = instance_masks(
            worker.renderer, worker.K, placed, labels, coverage, worker.box_corners
        )
        t3 = time.perf_counter()
        rgb = worker.develop(rng, composite(render, labels, background))
        t4 = time.perf_counter()
        worker.job.layout.write_image(
            index, rgb, [m.full for m in masks], [m.visible for m in masks], {"gt": []}
        )
        t5 = time.perf_counter()
        for key, dt in zip(totals, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True):
            totals[key] += dt
    worker.renderer.release()
    return {k: 1000 * v / n for k, v in totals.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=400)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--scenes", nargs="+", choices=sorted(SCENES), default=list(SCENES))
    parser.add_argument("--lmo", type=Path, default=SHARED / "data" / "lmo")
    add_results_option(parser)
    args = parser.parse_args()
    objects = load_objects(args.lmo / "models")
    load_before = os.getloadavg()
    runs, stages = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for scene in args.scenes:
            stages[scene] = time_stages(
                args.lmo, objects, min(args.n, 100), Path(tmp) / f"stages_{scene}", scene
            )
            for workers in args.workers:
                runs[f"{scene}/{workers}"] = time_pipeline(
                    Path(tmp) / f"{scene}_w{workers}", args.lmo, objects, args.n, workers, scene
                )
    command = (
        f"python benchmarks/render_speed.py --n {args.n} --workers "
        + " ".join(map(str, args.workers))
        + " --scenes "
        + " ".join(args.scenes)
    )
    result = {
        "command": command,
        "images": args.n,
        "size": "640x480",
        "meshes": "LM-O (8 objects; tabletop 1-8 per image, float 3-8)",
        "scenes": {name: SCENES[name].__class__.__name__ for name in args.scenes},
        "cpu_count": os.cpu_count(),
        "loadavg_before": load_before,
        "loadavg_after": os.getloadavg(),
        "runs": runs,
        "stage_ms_one_process": stages,
    }
    lines = [
        "# bislim6d synth render speed (LM-O meshes, 640x480, full pipeline)",
        "",
        f"Command: `{command}`  ",
        f"CPUs: {result['cpu_count']}; load average before/after: "
        f"{load_before[0]:.2f} / {result['loadavg_after'][0]:.2f} (other jobs share the machine)",
        "",
        "images/s is wall-clock throughput on this shared machine. CPU ms/image is the CPU",
        "time of all processes (worker start-up included) per image; the idle-2-core bound",
        "= 2 cores / CPU time per image, the rate both cores would give without other jobs.",
        "Scenes are the CLI defaults of each `--scene` mode.",
        "",
        "| scene | workers | images | seconds | images/s | CPU ms/image "
        "| idle-2-core bound, images/s |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, r in runs.items():
        scene, workers = key.split("/")
        lines.append(
            f"| {scene} | {workers} | {args.n} | {r['seconds']:.1f} | {r['images_per_s']:.1f} | "
            f"{1000 * r['cpu_s_per_image']:.0f} | {2 / r['cpu_s_per_image']:.1f} |"
        )
    for scene, times in stages.items():
        lines += ["", f"Stages of `{scene}`, one process, ms per image:", ""]
        lines += [f"- {k}: {v:.1f}" for k, v in times.items()]
    write_results("render_speed", result, lines, args.out)


if __name__ == "__main__":
    main()
