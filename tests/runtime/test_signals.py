"""SIGINT and SIGTERM stop a run cleanly and keep what it finished."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest

from bislim6d.runtime.signals import stop_on_signals

from .test_cli import one_object_model

IMAGES = 300  # far more than a run gets through between its first output and the signal


def test_first_signal_asks_to_stop_second_stops_at_once(capsys):
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit) as info, stop_on_signals("nothing lost") as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        assert stop.requested
        os.kill(os.getpid(), signal.SIGTERM)
        raise AssertionError("the second signal did not stop the block")
    assert info.value.code == 128 + signal.SIGTERM
    assert capsys.readouterr().err == "Interrupted by SIGTERM: stopped early; nothing lost\n"
    assert signal.getsignal(signal.SIGTERM) is before


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A model and a folder of IMAGES 640x480 noise images (hard links of one file)."""
    root = tmp_path_factory.mktemp("signals")
    model = one_object_model(root / "model.onnx")
    images = root / "images"
    images.mkdir()
    first = images / "000000.png"
    cv2.imwrite(str(first), np.random.default_rng(0).integers(0, 255, (480, 640, 3), np.uint8))
    for i in range(1, IMAGES):
        os.link(first, images / f"{i:06d}.png")
    return model, images


def _predict_until_first_output(model, images, out):
    code = "from bislim6d.runtime.cli import main; main()"
    args = [sys.executable, "-c", code, "predict", str(model), str(images), "--out", str(out)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not list((out / "json").glob("*.json")):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no output after 120 s"
        time.sleep(0.005)
    return proc


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_predict_keeps_consistent_results(folder, tmp_path, signum):
    model, images = folder
    out = tmp_path / "out"
    proc = _predict_until_first_output(model, images, out)
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, stderr
    assert f"Interrupted by {signal.Signals(signum).name}: stopped early" in stderr
    assert "Traceback" not in stderr
    documents = [json.loads(p.read_text()) for p in (out / "json").glob("*.json")]
    assert 1 <= len(documents) < IMAGES
    posed = {d["im_id"] for d in documents if any(det["pose_ok"] for det in d["detections"])}
    rows = (out / "results_bop.csv").read_text().splitlines()
    assert rows[0].startswith("scene_id,im_id")
    assert {int(row.split(",")[1]) for row in rows[1:]} == posed  # every finished image
    assert f"{len(documents)} image" in stdout
    assert not [p for p in out.rglob("*") if ".partial" in p.name]
