"""The camera API on a real server (uvicorn, simulated arm): calibration and photo uploads,
the measure flow moving the arm through the safety core, corrections applied as trims on the
server, bad uploads refused with nothing applied, the E-stop answering during heavy uploads."""

from __future__ import annotations

import itertools
import threading

import cv2
import httpx
import numpy as np
import pytest

from tests.camera import flow, scenes
from tests.camera.test_intrinsics import GOOD_TILTS, board_photos
from tests.support.server import confirmed_client, start_server, wait_for


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    srv = start_server(tmp_path_factory.mktemp("camera"))
    try:
        yield srv
    finally:
        srv.stop()
        srv.assert_no_tracebacks()


@pytest.fixture(scope="module")
def api(server):
    return confirmed_client(server, "camera-test")


def at_pose(server, q) -> bool:
    s = server.state()
    return s["mode"] == "idle" and np.allclose(s["joints"], q, atol=0.2)


def jpeg(name: str, data: bytes) -> tuple:
    return (name, data, "image/jpeg")


@pytest.fixture(scope="module")
def calibrated(api):
    r = api.post("/camera/locate", files={"photo": jpeg("a.jpg", flow.pose_photo([0] * 5, 0))})
    assert r.status_code == 409 and r.json()["error"]["code"] == "uncalibrated"
    assert "photograph the ChArUco board" in r.json()["error"]["message"]
    photos = [("photos", jpeg(f"b{k}.jpg", d)) for k, d in enumerate(board_photos(GOOD_TILTS))]
    r = api.post("/camera/calibrate", files=photos, timeout=120)
    assert r.status_code == 200, r.text
    assert r.json()["used"] == 12
    return r.json()


def test_targets_and_printables_are_served(api):
    assert api.get("/camera/targets").json()["sheet"]["ids"] == list(scenes.TARGETS.sheet.ids)
    r = api.get("/camera/targets/sheet.svg")
    assert r.headers["content-type"].startswith("image/svg+xml") and 'width="297mm"' in r.text
    assert api.get("/camera/targets/nope.svg").status_code == 404


def test_measure_steps_refuse_what_is_not_ready(server, api, calibrated):
    """The full flow (to the trims on the server) is the page's test, test_measure_page.py."""
    cam = api.get("/camera").json()["camera"]
    assert abs(cam["focal_px"] - scenes.CAM.K[0, 0]) / scenes.CAM.K[0, 0] < 0.01
    r = api.post("/camera/measure/apply", json={"confirm": True})
    assert r.status_code == 409 and r.json()["error"]["code"] == "no_fit"
    poses = api.post("/camera/measure/start", json={"n": 8}).json()["session"]["poses"]
    assert len(poses) == 8
    # a photo before the arm is there is refused, nothing recorded
    r = api.post("/camera/measure/photo", data={"index": "3"},
                 files={"photo": jpeg("p.jpg", flow.pose_photo(poses[3], 3))})  # fmt: skip
    assert r.status_code == 409 and r.json()["error"]["code"] == "not_at_pose"
    assert "move it there and wait until it stops" in r.json()["error"]["message"]
    assert api.post("/camera/measure/go", json={"index": 0}).status_code == 200
    wait_for(lambda: at_pose(server, poses[0]), 60, what="pose 0")
    first = {"photo": jpeg("p.jpg", flow.pose_photo(poses[0], 0))}
    r = api.post("/camera/measure/photo", data={"index": "0"}, files=first, timeout=60)
    assert r.status_code == 200, r.text
    row = r.json()["session"]["table"]["rows"][0]
    assert row["pose"] == 1 and row["error_mm"] > 1.0  # the horns are off
    r = api.post("/camera/measure/fit")
    assert r.status_code == 422 and "the fit needs 8" in r.json()["error"]["message"]
    before = api.get("/bringup").json()["trims_us"]
    assert api.post("/camera/measure/apply", json={"confirm": True}).status_code == 409
    assert api.get("/bringup").json()["trims_us"] == before  # nothing applied


@pytest.mark.parametrize(
    ("what", "data", "code", "status"),
    [
        ("not an image", b"GIF89a....", "not_an_image", 422),
        ("too small", cv2.imencode(".jpg", np.zeros((200, 300), np.uint8))[1].tobytes(),
         "too_small", 422),
    ],
)  # fmt: skip
def test_bad_photos_are_refused(api, calibrated, what, data, code, status):
    r = api.post("/camera/locate", files={"photo": jpeg("x.jpg", data)})
    assert r.status_code == status and r.json()["error"]["code"] == code, (what, r.text)


def test_a_foreign_origin_cannot_upload(server, calibrated):
    headers = {"Origin": "http://evil.example", "X-Client-Id": "camera-test"}
    r = httpx.post(server.url + "/api/v1/camera/calibrate", headers=headers,
                   files={"photos": jpeg("b.jpg", b"x")})  # fmt: skip
    assert r.status_code == 403


def test_the_estop_answers_during_heavy_uploads(server, api, calibrated):
    """A 50 MB upload is refused unread (413) and a 20 MB photo is decoded off the loop: the
    E-stop posted while both are in flight answers before the photo's answer."""
    big = np.random.default_rng(0).integers(0, 255, (3000, 4000, 3), dtype=np.uint8)
    heavy = cv2.imencode(".jpg", big, [cv2.IMWRITE_JPEG_QUALITY, 100])[1].tobytes()
    assert 10e6 < len(heavy) < 25 * 2**20
    order: list[str] = []
    sending = threading.Event()
    answers: dict[str, httpx.Response] = {}

    def post(name, payload):
        def body():
            yield payload[:65536]
            sending.set()
            for i in range(65536, len(payload), 1 << 20):
                yield payload[i : i + (1 << 20)]

        boundary = "camtest"
        head = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"photo\"; "
                f"filename=\"h.jpg\"\r\nContent-Type: image/jpeg\r\n\r\n").encode()  # fmt: skip
        payload = head + payload + f"\r\n--{boundary}--\r\n".encode()
        r = httpx.post(server.url + "/api/v1/camera/locate", content=body(), timeout=120,
                       headers={"Content-Type": f"multipart/form-data; boundary={boundary}",
                                "Content-Length": str(len(payload)),
                                "X-Client-Id": "camera-test"})  # fmt: skip
        answers[name] = r
        order.append(name)

    for name, payload in (("50MB", b"\0" * (50 * 2**20)), ("heavy", heavy)):
        sending.clear()
        t = threading.Thread(target=post, args=(name, payload))
        t.start()
        assert sending.wait(30)
        r = httpx.post(server.url + "/api/v1/estop", json={}, timeout=10)
        order.append("estop")
        assert r.status_code == 200
        t.join(120)
        assert server.state()["estop"]
        api.post("/reset", json={})
    assert answers["50MB"].status_code == 413
    assert "up to 25 MB" in answers["50MB"].json()["error"]["message"]
    assert answers["heavy"].status_code == 422  # 4000x3000, not the calibrated 1280x720
    assert answers["heavy"].json()["error"]["code"] == "camera_mismatch"
    assert order.index("estop", order.index("50MB") + 1) < order.index("heavy")


def test_a_calibration_upload_does_not_hold_the_state_stream(server, api, calibrated):
    """The server's own state frames (50 Hz) keep coming while 12 board photos are decoded,
    detected and calibrated: their longest pause stays within 100 ms, or within 50 ms of the
    longest pause over the 60 frames just before (a busy machine), in one of 3 attempts."""
    from tests.support.server import WsClient

    photos = [("photos", jpeg(f"b{k}.jpg", d)) for k, d in enumerate(board_photos(GOOD_TILTS))]
    watch = WsClient(server, "camera-watch")
    results = []
    try:
        for _ in range(3):
            since = watch.mark()
            first = watch.state(timeout=5, since=since)["seq"]
            watch.state(lambda m, n=first + 60: m["seq"] >= n, timeout=30, since=since)
            before = [m["time"] for m in watch.states(since)]
            peer = max(b - a for a, b in itertools.pairwise(before))
            since = watch.mark()
            r = api.post("/camera/calibrate", files=photos, timeout=120)
            assert r.status_code == 200, r.text
            seq = watch.state(timeout=5)["seq"]  # a frame after the answer closes the window
            during = [m["time"] for m in watch.states(since) if m["seq"] <= seq]
            gap = max(b - a for a, b in itertools.pairwise(during))
            results.append((round(gap * 1000), round(peer * 1000), len(during)))
            if gap <= max(0.100, peer + 0.050):
                break
    finally:
        watch.close()
    print("longest pause of the state stream during a calibration (ms, peer ms, frames):",
          results)  # fmt: skip
    assert any(g <= max(100, p + 50) for g, p, _ in results), results
    # the window held the calibration: several frames, each gap measured (on a quiet machine
    # 12 photos calibrate in about 160 ms, 8 frames)
    assert all(n >= 5 for _, _, n in results)


def test_uploads_need_the_token_like_every_other_write(tmp_path):
    srv = start_server(tmp_path, "--token", "camera-secret")
    try:
        photo = {"photo": jpeg("a.jpg", b"\xff\xd8 not really")}
        for token in (None, "wrong"):
            headers = {"X-Client-Id": "intruder"}
            if token:
                headers["Authorization"] = f"Bearer {token}"
            r = httpx.post(srv.url + "/api/v1/camera/locate", headers=headers, files=photo)
            assert r.status_code == 401, r.text
            r = httpx.post(srv.url + "/api/v1/camera/measure/start", headers=headers, json={})
            assert r.status_code == 401
        r = srv.client("owner").post("/camera/locate", files=photo)  # with the token
        assert r.status_code == 409 and r.json()["error"]["code"] == "uncalibrated"
    finally:
        srv.stop()
    srv.assert_no_tracebacks()
