"""A minimal viser client for tests: one real WebSocket to the 3D view (through the pendant's
same-origin relay), reading what the server sends as a browser would, and sending what a
browser sends when a person drags the gizmo, clicks a button or moves a slider.

The server's frames are viser's wire format: two little-endian uint64 (msgpack size, zstd size),
the zstd-compressed msgpack ``{"messages": [...]}``, then raw binary buffers (big arrays, which
these tests do not read). A client message is one msgpack map with a ``type``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import httpx
import msgspec
import viser
import zstandard
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from tests.support.server import wait_for

PROTOCOL = f"viser-v{viser.__version__}"
_SCENE_FIELDS = {
    "SetPositionMessage": "position",
    "SetOrientationMessage": "wxyz",
    "SetSceneNodeVisibilityMessage": "visible",
}


def decode_frame(raw: bytes) -> list[dict]:
    size = int.from_bytes(raw[:8], "little")
    zsize = int.from_bytes(raw[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(raw[16 : 16 + zsize], max_output_size=size)
    return msgspec.msgpack.decode(inner)["messages"]


def encode(message: dict) -> bytes:
    return msgspec.msgpack.encode(message)


def drag_messages(name: str, position, wxyz) -> list[bytes]:
    """A gizmo drag as the browser reports it: start, the new pose, end."""
    node = {"name": name, "owner": ""}  # "": a node of the server's (shared) scene
    pose = {"wxyz": [float(v) for v in wxyz], "position": [float(v) for v in position]}
    return [
        encode({"type": "TransformControlsDragStartMessage", **node}),
        encode({"type": "TransformControlsUpdateMessage", **node, **pose}),
        encode({"type": "TransformControlsDragEndMessage", **node}),
    ]


class ViserClient:
    """GUI elements by uuid (type, label, value, disabled, markdown...), scene nodes by name
    (position, wxyz, visible) and notifications, as the server last described them."""

    def __init__(self, url: str, **connect_kw: Any) -> None:
        """``connect_kw`` go to websockets' ``connect`` (``origin``, ``additional_headers``...)."""
        self._ws = connect(
            url, subprotocols=[PROTOCOL], max_size=None, open_timeout=10, **connect_kw
        )
        self._lock = threading.RLock()  # the queries below also run inside wait()
        self.gui: dict[str, dict[str, Any]] = {}
        self.scene: dict[str, dict[str, Any]] = {}
        self.notifications: list[dict[str, Any]] = []
        self._reader = threading.Thread(target=self._read, name="viser-test-client", daemon=True)
        self._reader.start()
        # viser counts a client as connected (its clicks and drags have a client) from the
        # first camera report, which a browser sends as soon as it has drawn the scene
        self._send(
            {
                "type": "ViewerCameraMessage",
                "wxyz": [1.0, 0.0, 0.0, 0.0],
                "position": [0.42, -0.46, 0.38],
                "fov": 1.0,
                "near": 0.01,
                "far": 100.0,
                "image_height": 720,
                "image_width": 1280,
                "look_at": [0.13, 0.0, 0.17],
                "up_direction": [0.0, 0.0, 1.0],
            }
        )

    def close(self) -> None:
        self._ws.close()
        self._reader.join(timeout=5)

    def __enter__(self) -> ViserClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- what the server says -----------------------------------------------------------------
    def _read(self) -> None:
        try:
            while True:
                messages = decode_frame(self._ws.recv())
                with self._lock:
                    for m in messages:
                        self._apply(m)
        except ConnectionClosed:
            return

    def _apply(self, m: dict) -> None:
        kind = m["type"]
        if kind in _SCENE_FIELDS:
            self.scene.setdefault(m["name"], {})[_SCENE_FIELDS[kind]] = m[_SCENE_FIELDS[kind]]
        elif kind == "RemoveSceneNodeMessage":
            self.scene.pop(m["name"], None)
        elif kind == "GuiUpdateMessage":
            self.gui.setdefault(m["uuid"], {}).update(m["updates"])
        elif kind == "GuiRemoveMessage":
            self.gui.pop(m["uuid"], None)
        elif kind.startswith("Gui") and "container_uuid" in m:  # a new element
            element = {"type": kind, "container": m["container_uuid"], **m.get("props", {})}
            if "value" in m:
                element["value"] = m["value"]
            self.gui.setdefault(m["uuid"], {}).update(element)
        elif kind == "NotificationShowMessage":
            self.notifications.append(m["props"])

    def wait(self, predicate: Callable[[ViserClient], Any], timeout: float = 10.0, what=""):
        def check():
            with self._lock:
                return predicate(self)

        return wait_for(check, timeout=timeout, what=what or "the 3D view")

    def uuid(self, label: str, kind: str | None = None) -> str:
        with self._lock:
            found = [
                u
                for u, e in self.gui.items()
                if e.get("label") == label and (kind is None or e.get("type") == kind)
            ]
        assert len(found) == 1, f"{len(found)} GUI elements labelled {label!r}"
        return found[0]

    def element(self, label: str) -> dict[str, Any]:
        with self._lock:
            return dict(self.gui[self.uuid(label)])

    def markdown_texts(self) -> list[str]:
        """The text of every markdown element, in no particular order."""
        with self._lock:
            return [e.get("_markdown", "") for e in self.gui.values()]

    def markdown_in(self, folder: str) -> str:
        """The text of the (first) markdown element inside the folder labelled ``folder``."""
        with self._lock:
            fid = self.uuid(folder, "GuiFolderMessage")
            for e in self.gui.values():
                if e.get("type") == "GuiMarkdownMessage" and e.get("container") == fid:
                    return e.get("_markdown", "")
        raise AssertionError(f"no markdown in folder {folder!r}")

    # ---- what a person does ------------------------------------------------------------------
    def _send(self, message: dict) -> None:
        self._ws.send(encode(message))

    def send(self, message: dict) -> None:
        """Any client message, e.g. a slider update by uuid."""
        self._send(message)

    def drag(self, name: str, position, wxyz) -> None:
        for raw in drag_messages(name, position, wxyz):
            self._ws.send(raw)

    def set_value(self, label: str, value: Any) -> None:
        uuid = self.uuid(label)
        self._send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})

    def click(self, label: str) -> None:
        """A button press (the browser sends it only when the button is enabled)."""
        self.set_value(label, True)


def view_key(srv, client_id: str | None, **headers) -> httpx.Response:
    """``POST /viser/key`` as the pendant page asks for its own 3D view's key (``srv``: a
    server with ``url``); no X-Client-Id when ``client_id`` is None."""
    h = {"X-Client-Id": client_id} if client_id else {}
    return httpx.post(f"{srv.url}/viser/key", headers={**h, **headers}, timeout=5)


def page_view(srv, client_id: str) -> ViserClient:
    """The page's own 3D view, connected with its key, once it says it is the page's."""
    r = view_key(srv, client_id)
    r.raise_for_status()
    view = ViserClient(f"ws://127.0.0.1:{srv.port}/viser/k/{r.json()['key']}")
    view.wait(lambda c: any("control: this page" in t for t in c.markdown_texts()),
              what="the view is the page's")  # fmt: skip
    return view
