"""Render a whole synthetic dataset: per-image seeds, a worker pool, resumable chunks.

Image ``i`` depends only on (seed, i): its generator is ``default_rng([seed, i])``, so any
subset of images (a chunk, a resumed run, another worker count) comes out identical. In
a sequence, the scene of image ``i`` also comes from its sequence's generator.
Each worker process owns its own EGL context and does everything for its images
(scene, rendering, masks, compositing, encoding, writing); the parent only tracks
progress and merges each finished scene's records into its JSON files.
"""

from __future__ import annotations

import contextlib
import functools
import multiprocessing as mp
import signal
import threading
from collections import Counter
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from bislim6d.runtime.errors import Bislim6dError, DatasetError
from bislim6d.runtime.keypoints import keypoints_from_vertices

from .annotate import instance_masks
from .backgrounds import BackgroundSource, load_backgrounds
from .compositing import NoiseBank, camera_effects, composite
from .lighting import sample_lighting, sample_room_lighting
from .objects import SynthObject, load_mesh
from .primitives import PRIMITIVES, TEXTURED_PRIMITIVES
from .renderer import Lighting, Renderer, RoomLighting
from .scene import Placed, SceneConfig, sample_scene
from .sensor import Sensor
from .sequence import sample_camera_path, seen_from
from .tabletop import (
    TabletopAssets,
    TabletopConfig,
    TabletopScene,
    restable,
    sample_tabletop,
)
from .textures import TextureBank
from .writer import Layout


@dataclass(frozen=True)
class SynthJob:
    """Everything that fixes the images of a dataset (besides the objects).

    Attributes:
        K: (3, 3) intrinsics as nested lists.
        size: (width, height) px.
        seed: base seed.
        scene: scene sampling settings: objects floating in front of a background
            (``SceneConfig``, the ``float`` mode) or resting on a table (``TabletopConfig``).
        backgrounds: background image paths (empty: procedural backgrounds); in table-top
            scenes they are also the photo textures.
        layout: where the files go.
        sequences: table-top scenes in sequences, each scene folder (``layout.scene_size``
            frames) one still scene seen by a camera moving smoothly (``sequence``);
            False: independent images.
    """

    K: list
    size: tuple[int, int]
    seed: int
    scene: SceneConfig | TabletopConfig
    backgrounds: tuple[str, ...]
    layout: Layout
    sequences: bool = False

    def settings(self) -> dict:
        """JSON-able description used to refuse resuming with different settings."""
        scene = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self.scene).items()}
        if isinstance(self.scene, TabletopConfig):  # float settings stay as they always were
            scene["mode"] = self.scene.MODE
        settings = {
            "K": self.K, "size": list(self.size), "seed": self.seed, "scene": scene,
            "backgrounds": list(self.backgrounds), "format": self.layout.fmt,
            "scene_size": self.layout.scene_size, "split": self.layout.split,
        }  # fmt: skip
        if self.sequences:  # datasets of independent images keep their settings
            settings["sequence_frames"] = self.layout.scene_size
        return settings


@dataclass
class RenderedImage:
    """One finished image.

    Attributes:
        rgb: (H, W, 3) uint8 RGB.
        masks, visible: per annotated instance, (H, W) bool full and visible masks.
        record: {"gt": [...], "camera": {...}, "gt_info": [...]} for the scene JSONs.
    """

    rgb: np.ndarray
    masks: list[np.ndarray]
    visible: list[np.ndarray]
    record: dict


class ImageRenderer:
    """Renders and writes single images; one per process (it holds a GL context)."""

    def __init__(self, job: SynthJob, objects: list[SynthObject]) -> None:
        self.job, self.objects = job, objects
        self.K = np.array(job.K, np.float64)
        self.renderer = Renderer(*job.size)
        self.box_corners = {}
        for obj in objects:
            self.renderer.add_mesh(str(obj.obj_id), obj.mesh)
            self.box_corners[str(obj.obj_id)] = keypoints_from_vertices(obj.mesh.vertices)[1:]
        for name, make in PRIMITIVES.items():
            self.renderer.add_mesh(name, make())
        images = load_backgrounds([Path(p) for p in job.backgrounds], job.size)
        self.backgrounds = BackgroundSource(images, job.size)
        if isinstance(job.scene, TabletopConfig):
            self.tabletop = self._tabletop_assets(images)
            self.camera = Sensor(job.size, job.seed)
        else:
            self.tabletop = None
            self.camera = functools.partial(camera_effects, noise=NoiseBank(job.size, job.seed))

    def _tabletop_assets(self, photos: list[np.ndarray]) -> TabletopAssets:
        """Upload the textured primitives, distractor meshes and textures; their Restables."""
        for name, make in TEXTURED_PRIMITIVES.items():
            textured = make()
            self.renderer.add_mesh(name, textured.mesh, tex=textured.tex)
        distractors = []
        for i, path in enumerate(self.job.scene.distractor_meshes):
            mesh = load_mesh(Path(path))
            self.renderer.add_mesh(f"distractor_{i}", mesh)
            distractors.append(restable(f"distractor_{i}", mesh))
        bank = TextureBank(photos, self.job.seed)
        self.renderer.set_textures(bank.layers)
        restables = [restable(str(o.obj_id), o.mesh) for o in self.objects]
        return TabletopAssets(self.objects, restables, distractors, bank)

    def compose(
        self, rng: np.random.Generator
    ) -> tuple[list[Placed], Lighting | RoomLighting, np.ndarray]:
        """The scene, its lighting and the (H, W, 3) uint8 background of one image."""
        if self.tabletop is not None:
            scene, light, background = self._tabletop_scene(rng)
            return scene.placed, light, background
        placed = sample_scene(rng, self.job.scene, self.objects, self.K, self.job.size)
        light = sample_lighting(rng)
        return placed, light, self.backgrounds.sample(rng)

    def _tabletop_scene(
        self, rng: np.random.Generator
    ) -> tuple[TabletopScene, RoomLighting, np.ndarray]:
        """A table-top scene, its lighting and the (H, W, 3) uint8 background."""
        scene = sample_tabletop(rng, self.job.scene, self.tabletop)
        light = sample_room_lighting(rng, scene.R_wc)
        return scene, light, self.backgrounds.sample(rng)

    def compose_sequence_frame(self, index: int) -> tuple[list[Placed], RoomLighting, np.ndarray]:
        """``compose`` for image ``index`` of a sequence: its sequence's scene, lighting
        and background (drawn from (seed, sequence, frames)) seen from its frame's camera."""
        frames = self.job.layout.scene_size
        rng = np.random.default_rng([self.job.seed, index // frames, frames])
        scene, light, background = self._tabletop_scene(rng)
        path = sample_camera_path(rng, self.job.scene, scene.target)
        placed, light = seen_from(scene, light, *path.camera(index % frames))
        return placed, light, background

    def develop(self, rng: np.random.Generator, image: np.ndarray) -> np.ndarray:
        """The camera's effects on the composited (H, W, 3) uint8 RGB image: a Kinect-like
        sensor for table-top scenes, colour jitter, blur and noise for floating ones."""
        return self.camera(rng, image)

    def render(self, index: int) -> RenderedImage:
        """Image ``index`` with its masks and BOP record (not written)."""
        rng = np.random.default_rng([self.job.seed, index])
        if self.job.sequences:
            placed, light, background = self.compose_sequence_frame(index)
        else:
            placed, light, background = self.compose(rng)
        render, labels, coverage = self.renderer.render(self.K, [p.item for p in placed], light)
        masks = instance_masks(self.renderer, self.K, placed, labels, coverage, self.box_corners)
        rgb = self.develop(rng, composite(render, labels, background))
        # Instances with no visible pixel (outside the image or hidden) are not annotated.
        instances = [p for p in placed if p.obj_id is not None]
        kept = [(p, m) for p, m in zip(instances, masks, strict=True) if m.info["px_count_visib"]]
        record = {
            "gt": [
                {
                    "cam_R_m2c": p.item.R.reshape(-1).tolist(),
                    "cam_t_m2c": p.item.t.tolist(),
                    "obj_id": p.obj_id,
                }
                for p, _ in kept
            ],
            "camera": {"cam_K": self.K.reshape(-1).tolist(), "depth_scale": 1.0},
            "gt_info": [m.info for _, m in kept],
        }
        return RenderedImage(rgb, [m.full for _, m in kept], [m.visible for _, m in kept], record)

    def write(self, index: int) -> int:
        """Render image ``index`` and write its files; returns the index."""
        out = self.render(index)
        self.job.layout.write_image(index, out.rgb, out.masks, out.visible, out.record)
        return index


_WORKER: ImageRenderer | None = None
_INIT_ERROR: Bislim6dError | None = None


def _init_worker(job: SynthJob, objects: list[SynthObject]) -> None:
    global _WORKER, _INIT_ERROR
    cv2.setNumThreads(1)  # one process per core already
    try:
        _WORKER = ImageRenderer(job, objects)
    except Bislim6dError as exc:  # raised from _work: a pool restarts failed initialisers forever
        _INIT_ERROR = exc
    except Exception as exc:  # any other failure too (a missing module, a GL driver error)
        _INIT_ERROR = Bislim6dError(f"a render worker could not start: {type(exc).__name__}: {exc}")


def _work(indices: list[int]) -> list[int]:
    if _INIT_ERROR is not None:
        raise _INIT_ERROR
    assert _WORKER is not None
    return [_WORKER.write(i) for i in indices]


def render_dataset(
    job: SynthJob, objects: list[SynthObject], n: int, workers: int, progress: bool = True
) -> int:
    """Render images 0..n-1 that are not yet written, then close every complete scene.

    Returns:
        the number of images rendered by this call.
    """
    layout = job.layout
    open_scenes = sorted({layout.locate(i)[0] for i in range(n)} - _done_scenes(layout, n))
    pending = [
        i for i in range(n) if layout.locate(i)[0] in open_scenes and not layout.image_done(i)
    ]
    remaining = Counter(layout.locate(i)[0] for i in pending)
    for scene_id in open_scenes:
        if remaining[scene_id] == 0:
            _finish(layout, scene_id, n)
    bar = tqdm(total=n, initial=n - len(pending), unit="img", disable=not progress, desc="synth")
    if pending:
        for index in _run(job, objects, pending, workers):
            bar.update(1)
            scene_id = layout.locate(index)[0]
            remaining[scene_id] -= 1
            if remaining[scene_id] == 0:
                _finish(layout, scene_id, n)
    bar.close()
    return len(pending)


def _done_scenes(layout: Layout, n: int) -> set[int]:
    return {s for s in range(layout.locate(n - 1)[0] + 1) if layout.scene_done(s)} if n else set()


def _finish(layout: Layout, scene_id: int, n: int) -> None:
    first = scene_id * layout.scene_size
    layout.finish_scene(
        scene_id, [layout.locate(i)[1] for i in range(first, min(n, first + layout.scene_size))]
    )


def _run(job: SynthJob, objects: list[SynthObject], indices: list[int], workers: int):
    if workers <= 1:
        worker = ImageRenderer(job, objects)
        try:
            yield from (worker.write(i) for i in indices)
        finally:
            worker.renderer.release()
        return
    # A fresh process per worker (no GL state crosses a fork). An executor, not a Pool: a
    # worker that dies (a crash in the GL driver, the OOM killer) breaks it, where a Pool
    # would wait forever for the lost task.
    pool = ProcessPoolExecutor(workers, mp.get_context("spawn"), _init_worker, (job, objects))
    with _terminate_exits():
        try:
            yield from _finished(pool, indices, queued=2 * workers)
        except BrokenProcessPool:
            raise Bislim6dError(
                "a render worker died (a crash in the GL driver, or out of memory); the "
                "images finished so far are kept: rerun the same command to resume "
                "(--workers 1 shows the crash)"
            ) from None
        finally:
            pool.shutdown(cancel_futures=True)


def _finished(
    pool: ProcessPoolExecutor, indices: list[int], queued: int, chunk: int = 4
) -> Iterator[int]:
    """Indices as their images are written, in chunks of ``chunk``, ``queued`` at a time."""
    chunks = iter([indices[i : i + chunk] for i in range(0, len(indices), chunk)])
    running = set()
    while True:
        while len(running) < queued and (part := next(chunks, None)):
            running.add(pool.submit(_work, part))
        if not running:
            return
        done, running = wait(running, return_when=FIRST_COMPLETED)
        for future in done:
            yield from future.result()


@contextlib.contextmanager
def _terminate_exits():
    """Turn SIGTERM into SystemExit meanwhile, so that leaving the pool stops its workers."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def check_resumable(settings_path: Path, settings: dict, read) -> None:
    """Refuse to add images to a folder rendered with other settings."""
    if settings_path.is_file() and read(settings_path) != settings:
        raise DatasetError(
            f"{settings_path}: this folder was rendered with other settings; "
            "use the same options to resume, or another output folder"
        )
