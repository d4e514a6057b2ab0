"""WebSocket backpressure against a real server (issue 10, item 8): replies and events are
never dropped silently (all of them arrive, or the client is closed with a reason), only state
frames are coalesced, and one client's flood starves neither the link nor the other clients."""

from __future__ import annotations

import threading
import time

import httpx
import pytest

from tests.support.server import WsClient

CLOSE_CODES = (1008, 1013)


def acks_or_close(ws: WsClient, refs: set, timeout: float) -> tuple[int, int | None, str]:
    """Wait until every ref is acknowledged or the socket closed; (acks, close code, reason)."""
    deadline = time.monotonic() + timeout
    with ws.cond:
        while True:
            got = {m.get("ref") for m in ws.messages if m.get("type") == "ack"} & refs
            if len(got) == len(refs) or ws.closed or time.monotonic() > deadline:
                break
            ws.cond.wait(max(0.0, deadline - time.monotonic()))
    if ws.closed:
        return len(got), ws.ws.close_code, ws.ws.close_reason or ""
    return len(got), None, ""


def burst(ws: WsClient, n: int, tag: str) -> set:
    refs = {f"{tag}{i}" for i in range(n)}
    for ref in sorted(refs):
        ws.send({"type": "ping", "id": ref})
    return refs


@pytest.mark.parametrize("n", [50, 1000])
def test_a_burst_of_pings_gets_every_ack(server, ws_factory, n):
    ws = ws_factory(server, f"burst{n}")
    refs = burst(ws, n, "p")
    acks, code, reason = acks_or_close(ws, refs, 30)
    if code is not None:  # a client that cannot keep up may be closed, but with a reason
        assert code in CLOSE_CODES and reason, (code, reason)
    else:
        assert acks == n, f"{acks} acks for {n} pings"
    # acks come in the order the pings went
    order = [m["ref"] for m in ws.messages if m.get("type") == "ack" and m.get("ref") in refs]
    assert order == sorted(refs)[: len(order)]


def frame_rate(frames: list[dict]) -> float:
    """Frames per second by the server's own timestamps."""
    return (len(frames) - 1) / (frames[-1]["time"] - frames[0]["time"])


def test_a_flood_from_one_client_starves_neither_the_link_nor_the_others(server, ws_factory):
    n = 10_000
    watcher = ws_factory(server, "calm")
    # the rate without a flood, on this machine now (a busy one loses frames by itself)
    first = watcher.state()
    last = watcher.state(lambda s: s["time"] > first["time"] + 5, timeout=15, what="5 s of state")
    baseline = frame_rate([s for s in watcher.states() if first["seq"] <= s["seq"] <= last["seq"]])
    flooder = ws_factory(server, "flood")
    since, flood_since = watcher.mark(), flooder.mark()
    refs = {f"f{i}" for i in range(n)}
    sender = threading.Thread(
        target=lambda: [flooder.send({"type": "ping", "id": r}) for r in refs]
    )
    sender.start()
    acks, code, reason = acks_or_close(flooder, refs, 60)
    sender.join(10)
    # the flood's span by the server's clock: its first and last answer (acks carry its time)
    answered = [m["time"] for m in flooder.messages[flood_since:] if m.get("ref") in refs]
    assert answered, "no answer to the flood"
    t0, t1 = answered[0], answered[-1]
    if code is not None:
        assert code in CLOSE_CODES and reason, (code, reason)
    else:
        assert acks == n, f"{acks} acks for {n} pings"
    # the other client kept getting state at the full rate (the server's own timestamps)
    frames = [s for s in watcher.states(since) if t0 <= s["time"] <= t1]
    assert len(frames) > 10, f"flood took {t1 - t0:.2f} s, {len(frames)} frames"
    rate = frame_rate(frames)
    seqs = [s["seq"] for s in frames]
    lost = seqs[-1] - seqs[0] + 1 - len(seqs)  # frames sent while this client could not read
    figures = (
        f"{rate:.1f} frames/s to the other client during a {t1 - t0:.2f} s flood "
        f"({baseline:.1f} just before it, {lost} frames coalesced)"
    )
    # at least 45 frames/s; on a machine so busy that the OS alone costs the server frames
    # (it deschedules it for up to 0.6 s at load 12 on 2 cores), no fewer than just before
    assert rate >= min(45.0, baseline - 5.0), figures
    assert all(s["link"]["status"] == "connected" for s in frames)
    events = [m.get("event") for m in watcher.messages[since:] if m.get("type") == "event"]
    assert "link_lost" not in events, events
    assert httpx.get(server.url + "/healthz").json()["link"] == "connected"
    print(f"flood of {n}: {acks} acks; {figures}")
