"""Photo -> TCP cost at 1280x720 (issue 25: at most 150 ms on this machine): ``locate`` on
rendered JPEG photos of the base sheet and the gripper cube (decode, ArUco detection, edge
refinement of the corners, PnP of both targets, the chain to the base frame), next to its
peer measured in the same run on the same photos: OpenCV alone decoding the JPEG and
detecting the markers (the least any photo -> TCP must do), as a ratio.

Run: .venv/bin/python benchmarks/camera.py [--photos 30] [--seed 1]
Floor: the median wall time. Thread CPU time and wall time per photo; the load average is
printed (the machine is shared).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2

from app.camera import locate, markers, render
from app.camera.intrinsics import Camera
from kinematics.camera import plan, targets
from kinematics.robot import default_robot

FLOOR_MS = 150.0


def photos(n: int, seed: int) -> tuple[Camera, list[bytes]]:
    t, robot, cam = targets.load(), default_robot(), render.phone_camera()
    scene = render.Scene(t, cam)
    rng = np.random.default_rng(seed)
    out = []
    for q in plan.measuring_poses(robot, n, face_normals=t.cube.face_normals_tcp()):
        T_cs, T_cc = render.arm_view(t, robot, q, t.sheet.base(), t.cube.mount(), rng)
        out.append(scene.arm_photo(T_cs, T_cc, render.Look(blur_px=1.0), rng))
    return Camera(cam.K, cam.dist, cam.size), out


def timed(fn, items) -> tuple[list[float], list[float]]:
    cpu, wall = [], []
    for x in items:
        c, w = time.thread_time_ns(), time.perf_counter_ns()
        fn(x)
        cpu.append((time.thread_time_ns() - c) / 1e6)
        wall.append((time.perf_counter_ns() - w) / 1e6)
    return cpu, wall


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--photos", type=int, default=30)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    t = targets.load()
    cam, data = photos(args.photos, args.seed)
    det = markers.detector(t)

    def peer(jpeg: bytes) -> None:
        det.detectMarkers(cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_GRAYSCALE))

    def ours(jpeg: bytes) -> None:
        locate.locate(t, cam, jpeg)

    ours(data[0])  # warm up (caches, OpenCV's first call)
    peer(data[0])
    cpu, wall = timed(ours, data)
    pcpu, pwall = timed(peer, data)

    def p95(v):
        return float(np.percentile(v, 95))

    med, pmed = statistics.median(wall), statistics.median(pwall)
    print(f"load average {os.getloadavg()[0]:.2f}; {len(data)} photos 1280x720 JPEG, "
          f"cv2 {cv2.__version__}, threads {cv2.getNumThreads()}")  # fmt: skip
    print("| what | wall median ms | wall p95 ms | CPU median ms |")
    print("|---|---|---|---|")
    print(f"| photo -> TCP (locate) | {med:.1f} | {p95(wall):.1f} | {statistics.median(cpu):.1f} |")
    print(f"| peer: decode + detectMarkers | {pmed:.1f} | {p95(pwall):.1f} | "
          f"{statistics.median(pcpu):.1f} |")  # fmt: skip
    print(f"ratio locate / peer (median wall): {med / pmed:.2f}")
    ok = med <= FLOOR_MS
    print(
        f"floor: median wall <= {FLOOR_MS:g} ms: {'met' if ok else 'NOT met'} (p95 "
        f"{p95(wall):.1f} ms; wall time includes waiting for a CPU on a shared machine)"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
