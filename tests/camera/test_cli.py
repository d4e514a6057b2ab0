"""``armpendant camera`` as a lab runs it: the real command on rendered photos."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from tests.camera import scenes
from tests.camera.test_intrinsics import GOOD_TILTS, board_photos


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app", "camera", *args], capture_output=True, text=True, timeout=120
    )


def test_calibrate_then_locate_prints_the_tcp(tmp_path):
    paths = []
    for k, data in enumerate(board_photos(GOOD_TILTS)):
        paths.append(tmp_path / f"board{k:02}.jpg")
        paths[-1].write_bytes(data)
    camera = tmp_path / "camera.json"
    r = run("calibrate", *map(str, paths), "-o", str(camera))
    assert r.returncode == 0, r.stderr
    assert "calibrated from 12 of 12 photos" in r.stdout
    shot = scenes.arm_shots(4, seed=21)[2]
    photo = tmp_path / "arm.jpg"
    photo.write_bytes(shot.jpeg)
    r = run("locate", str(photo), "--camera", str(camera), "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    err = np.linalg.norm(np.array(out["tcp_mm"]) - shot.tcp_true)
    print(f"CLI TCP {out['tcp_mm']} vs true {np.round(shot.tcp_true, 2).tolist()}: {err:.2f} mm")
    assert err < 2.5
    assert out["quality"]["cube_faces"] >= 2

    bad = tmp_path / "notes.txt"
    bad.write_text("not a photo")
    r = run("locate", str(bad), "--camera", str(camera))
    assert r.returncode == 1
    assert "error: the upload (11 bytes) is not a JPEG or PNG image" in r.stderr


def test_targets_json_is_the_geometry_file():
    r = run("targets", "--json")
    assert r.returncode == 0
    data = json.loads(r.stdout)
    assert data["sheet"]["ids"] == list(scenes.TARGETS.sheet.ids)
    assert data["cube"]["edge_mm"] == scenes.TARGETS.cube.edge_mm
    assert data["dictionary"] == "DICT_4X4_50"
