"""The keep-out zones in the 3D view: a translucent box per zone and the table slab, as a
real viser server sends them to a real client, and in the pendant's own 3D view."""

from __future__ import annotations

import numpy as np
import pytest
import viser

from app.viewer.geometry import MM
from app.viewer.zones import draw_zones, zone_boxes
from kinematics import keepout as k
from tests.support.server import free_port
from tests.support.viser_client import ViserClient

pytestmark = pytest.mark.timeout(120)

ZONES = k.Zones(40.0, (k.Box("fixture", (190, 100, 140), (250, 160, 170)),))


def test_each_zone_is_a_box_the_table_a_slab_whose_top_is_z_min():
    (table, tc, ts), (box, bc, bs) = zone_boxes(ZONES)
    assert table == "/keepout/table" and tc[2] + ts[2] / 2 == pytest.approx(40.0)
    assert box == "/keepout/box0"
    assert np.allclose(bc, (220, 130, 155)) and np.allclose(bs, (60, 60, 30))
    assert [n for n, _, _ in zone_boxes(k.Zones(None))] == []


def test_a_viser_client_receives_the_zone_boxes():
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        draw_zones(server.scene, ZONES)
        with ViserClient(f"ws://127.0.0.1:{server.get_port()}") as view:
            view.wait(
                lambda v: "/keepout/box0" in v.scene and "/keepout/table" in v.scene,
                what="the zone boxes",
            )
            pos = np.asarray(view.scene["/keepout/box0"]["position"]) / MM
            assert np.allclose(pos, (220, 130, 155))
            assert view.scene["/keepout/table"]["visible"] is True
    finally:
        server.stop()


def test_the_pendant_3d_view_draws_the_table(pendant):
    """``armpendant serve`` with the shipped robot file: its table (z_min 0) is in the view."""
    with ViserClient(f"ws://127.0.0.1:{pendant.port}/viser") as view:
        view.wait(lambda v: "/keepout/table" in v.scene, what="the table in the 3D view")
        top = view.scene["/keepout/table"]["position"][2] / MM + 1.0  # 2 mm slab
        assert top == pytest.approx(0.0, abs=1e-6)
