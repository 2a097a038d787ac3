"""Fixtures for the synth tests: a renderer (skipped without EGL) and a PLY box mesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("moderngl", reason="moderngl (the [train] extra) is not installed")

from synth_helpers import HEIGHT, WIDTH, coloured_box  # noqa: E402

from bislim6d.export.synth.renderer import Renderer, RendererError  # noqa: E402
from bislim6d.runtime.ply import write_ply  # noqa: E402


def make_renderer(margin: int) -> Renderer:
    pytest.importorskip("moderngl", reason="moderngl (the [train] extra) is not installed")
    try:
        r = Renderer(WIDTH, HEIGHT, margin=margin)
    except RendererError as exc:
        pytest.skip(f"no headless OpenGL context here: {exc}")
    r.add_mesh("box", coloured_box((60.0, 40.0, 80.0)))
    r.add_mesh("plate", coloured_box((200.0, 200.0, 5.0)))
    return r


@pytest.fixture(scope="module")
def renderer() -> Renderer:
    r = make_renderer(margin=128)
    yield r
    r.release()


@pytest.fixture(scope="module", params=[128, 4], ids=["margin128", "margin4"])
def any_margin_renderer(request) -> Renderer:
    """Renderers whose margin does / does not hold a truncated object (solo pass then)."""
    r = make_renderer(margin=request.param)
    yield r
    r.release()


@pytest.fixture(scope="module")
def room_renderer() -> Renderer:
    """A renderer with the box, plate, a dense ball (lit per vertex), the textured
    primitives and a 3-layer texture array: plain white, a checkerboard, a ramp."""
    from bislim6d.export.synth.primitives import TEXTURED_PRIMITIVES, sphere_mesh

    r = make_renderer(margin=128)
    for name, make in TEXTURED_PRIMITIVES.items():
        textured = make()
        r.add_mesh(name, textured.mesh, tex=textured.tex)
    ball = sphere_mesh(rings=60, segments=80)
    ball.vertices = ball.vertices * 70.0
    r.add_mesh("ball", ball)
    size = 64
    checker = (np.indices((size, size)).sum(axis=0) // 8 % 2 * 255).astype(np.uint8)
    ramp = np.tile(np.linspace(0, 255, size).astype(np.uint8), (size, 1))
    layers = [np.full((size, size), 255, np.uint8), checker, ramp]
    r.set_textures(np.stack([np.repeat(layer[:, :, None], 3, axis=2) for layer in layers]))
    yield r
    r.release()


@pytest.fixture
def box_ply(tmp_path: Path) -> Path:
    """A 60 x 40 x 80 mm box written as a PLY file."""
    path = tmp_path / "box.ply"
    write_ply(path, coloured_box((60.0, 40.0, 80.0)))
    return path
