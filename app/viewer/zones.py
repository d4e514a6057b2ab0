"""The keep-out zones drawn in the 3D view: a translucent box per zone and the table plane
(a thin translucent slab whose top is the table's z_min), under the scene node ``/keepout``."""

from __future__ import annotations

import numpy as np

from kinematics.keepout import Zones

from .geometry import MM

ROOT = "/keepout"
BOX_RGB = (235, 60, 60)
TABLE_RGB = (150, 110, 80)
OPACITY = 0.25
TABLE_SIZE_MM = 1000.0  # the grid's square
TABLE_THICK_MM = 2.0


def zone_boxes(zones: Zones) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(scene name, centre, size), in mm, of every drawn zone: pure, for the scene and tests."""
    out = []
    if zones.table_z is not None:
        centre = np.array([0.0, 0.0, zones.table_z - TABLE_THICK_MM / 2])
        out.append((f"{ROOT}/table", centre, np.array([TABLE_SIZE_MM] * 2 + [TABLE_THICK_MM])))
    for i, box in enumerate(zones.boxes):
        lo, hi = np.asarray(box.lo, float), np.asarray(box.hi, float)
        out.append((f"{ROOT}/box{i}", (lo + hi) / 2, hi - lo))
    return out


def draw_zones(scene, zones: Zones) -> list:
    """Add the zones to a viser scene; their handles."""
    handles = [scene.add_frame(ROOT, show_axes=False)]
    for name, centre, size in zone_boxes(zones):
        table = name.endswith("/table")
        handles.append(
            scene.add_box(
                name,
                color=TABLE_RGB if table else BOX_RGB,
                dimensions=tuple(float(v) for v in size * MM),
                opacity=OPACITY,
                position=tuple(float(v) for v in centre * MM),
                cast_shadow=False,
            )
        )
    return handles
