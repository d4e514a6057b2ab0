"""Photo -> TCP on rendered photos with a known camera and known truth (issue 25 floors)."""

from __future__ import annotations

import numpy as np
import pytest

from app.camera import locate
from app.camera.photo import PhotoError
from tests.camera import scenes


@pytest.fixture(scope="module")
def shots():
    return scenes.arm_shots(30, seed=11)


def test_tcp_from_a_photo_meets_the_floors(shots):
    """Median error <= 1.0 mm and p95 <= 2.5 mm at 0.4-0.6 m, blur, noise, light, JPEG."""
    errors, distances, missed = [], [], []
    for k, s in enumerate(shots):
        try:
            found = locate.locate(scenes.TARGETS, scenes.TRUE_CAMERA, s.jpeg)
        except PhotoError as exc:
            missed.append((k, exc.code))
            continue
        errors.append(float(np.linalg.norm(found.tcp_base_mm - s.tcp_true)))
        distances.append(found.quality["distance_m"])
    med, p95 = float(np.median(errors)), float(np.percentile(errors, 95))
    print(f"TCP error over {len(errors)} photos: median {med:.3f} mm, p95 {p95:.3f} mm, "
          f"max {max(errors):.3f} mm; camera to cube {min(distances):.2f}-{max(distances):.2f} m; "
          f"not located: {missed}")  # fmt: skip
    assert len(errors) >= 27, f"photos not located: {missed}"
    assert min(distances) >= 0.38 and max(distances) <= 0.62
    assert med <= 1.0
    assert p95 <= 2.5
