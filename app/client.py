"""A small synchronous Python client for the armpendant REST API (docs/api.md).

    from app.client import PendantClient
    with PendantClient("http://127.0.0.1:8000", name="script") as arm:
        arm.confirm()
        home = arm.teach("home")
        arm.move_joints([0, 10, 20, 0, 0], speed_percent=30)
        arm.wait_idle()

Refusals raise ``PendantError`` carrying the API's ``code``, ``message`` and ``allowed``.
The client id is this client's secret (whoever sends it acts as this client): by default a
random one; ``name`` is what the others see. The state names the control holder by a tag:
``arm.in_control()`` tells whether it is this client.
"""

from __future__ import annotations

import secrets
import time
from typing import Any

import httpx

BUSY_MODES = ("moving", "jogging")


class PendantError(Exception):
    def __init__(self, status: int, code: str, message: str, allowed: Any = None) -> None:
        super().__init__(f"{status} {code}: {message}")
        self.status, self.code, self.message, self.allowed = status, code, message, allowed


def _poll(predicate, timeout: float, what: str, interval: float = 0.05):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(interval)


class PendantClient:
    def __init__(
        self,
        base_url: str = "http://127.0.0.1:8000",
        *,
        client_id: str | None = None,
        name: str | None = None,
        token: str | None = None,
        timeout: float = 10.0,
    ) -> None:
        client_id = client_id or "py-" + secrets.token_hex(16)
        headers = {"X-Client-Id": client_id}
        if name:
            headers["X-Client-Name"] = name
        if token:
            headers["Authorization"] = f"Bearer {token}"
        self.base_url = base_url.rstrip("/")
        self.client_id = client_id
        self._tag: str | None = None
        self._http = httpx.Client(base_url=self.base_url, headers=headers, timeout=timeout)

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> PendantClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- plumbing -------------------------------------------------------------------------

    def request(self, method: str, path: str, json: Any = None, **params: Any) -> Any:
        """One call under ``/api/v1`` (or an absolute path such as ``/healthz``)."""
        url = path if path.startswith("/healthz") else "/api/v1" + path
        resp = self._http.request(
            method, url, json=json, params={k: v for k, v in params.items() if v is not None}
        )
        if resp.status_code >= 400:
            try:
                err = resp.json()["error"]
            except (ValueError, KeyError, TypeError):
                err = {"code": "http_error", "message": resp.text}
            raise PendantError(
                resp.status_code,
                err.get("code", "http_error"),
                err.get("message", ""),
                err.get("allowed"),
            )
        if resp.headers.get("content-type", "").startswith("application/json"):
            return resp.json()
        return resp.text

    def _get(self, path: str) -> Any:
        return self.request("GET", path)

    def _post(self, path: str, body: dict | None = None) -> Any:
        return self.request("POST", path, json=body if body is not None else {})

    @staticmethod
    def _body(**fields: Any) -> dict:
        return {k: v for k, v in fields.items() if v is not None}

    # --- state and motion -----------------------------------------------------------------

    def health(self) -> dict:
        """``{"status": "ok"|"degraded", "link", "estop", "mode"}`` (503 when degraded)."""
        return self._http.get("/healthz").json()

    def state(self) -> dict:
        return self._get("/state")

    def robot(self) -> dict:
        return self._get("/robot")

    def control(self, action: str = "acquire") -> Any:
        return self._post("/control", {"action": action})

    def control_status(self) -> dict:
        """``{"owner": tag|None, "owner_name", "you": bool, "tag": this client's tag}``."""
        return self._get("/control")

    @property
    def tag(self) -> str:
        """The tag the state and events show for this client (not a secret)."""
        if self._tag is None:
            self._tag = self.control_status()["tag"]
        return self._tag

    def in_control(self) -> bool:
        return bool(self.control_status()["you"])

    def confirm(self) -> Any:
        return self._post("/confirm")

    def move_joints(
        self, joints, *, gripper: float | None = None, speed_percent: float | None = None
    ) -> Any:
        return self._post(
            "/move",
            self._body(
                joints=list(joints), gripper=gripper, speed_percent=speed_percent, kind="joint"
            ),
        )

    def move_linear(
        self,
        position,
        *,
        pitch: float | None = None,
        speed_percent: float | None = None,
        kind: str = "linear",
    ) -> Any:
        return self._post(
            "/move",
            self._body(
                position=list(position), pitch=pitch, speed_percent=speed_percent, kind=kind
            ),
        )

    def move_path(self, t, joints, speed_percent: float | None = None) -> Any:
        """Replay a recorded joint path (``t`` seconds from 0, 5 angles per sample) with its
        timing at ``speed_percent`` (25..200 %) of the recorded speed; the arm must be at
        the first sample."""
        return self._post("/path", self._body(t=t, joints=joints, speed_percent=speed_percent))

    def jog_step(
        self, axis, direction: int, step: float, *, mode: str = "joint", frame: str | None = None
    ) -> Any:
        return self._post(
            "/jog", self._body(mode=mode, axis=axis, direction=direction, step=step, frame=frame)
        )

    def stop(self) -> Any:
        return self._post("/stop")

    def estop(self) -> Any:
        return self._post("/estop")

    def reset(self) -> Any:
        return self._post("/reset")

    def set_speed(self, percent: float) -> Any:
        return self.request("PUT", "/speed", json={"percent": percent})

    def gripper(self, action: str | None = None, angle: float | None = None) -> Any:
        return self._post("/gripper", self._body(action=action, angle=angle))

    def fk(self, joints) -> dict:
        return self._post("/fk", {"joints": list(joints)})

    def wait_idle(self, timeout: float = 60.0, tol_deg: float = 0.5) -> dict:
        """Wait until the arm stands at its target; raises on E-stop or fault."""

        def settled():
            s = self.state()
            if s.get("estop") or s.get("mode") == "fault":
                raise PendantError(
                    409,
                    "estop_latched" if s.get("estop") else "fault",
                    s.get("message") or "the arm stopped",
                )
            if s.get("mode") in BUSY_MODES:
                return None
            pairs = list(zip(s.get("joints") or [], s.get("target") or [], strict=False))
            if s.get("gripper") is not None and s.get("target_gripper") is not None:
                pairs.append((s["gripper"], s["target_gripper"]))
            return s if all(abs(a - b) <= tol_deg for a, b in pairs) else None

        return _poll(settled, timeout, "the arm to stop at its target")

    # --- positions ------------------------------------------------------------------------

    def positions(self) -> list[dict]:
        return self._get("/positions")

    def position(self, position_id: int) -> dict:
        return self._get(f"/positions/{position_id}")

    def find_position(self, name: str) -> dict | None:
        key = name.strip().lower()
        return next((p for p in self.positions() if p["name"].lower() == key), None)

    def teach(self, name: str, joints=None, gripper: float | None = None) -> dict:
        """Store a position: the given joints, or where the arm is now."""
        return self._post(
            "/positions",
            self._body(name=name, joints=None if joints is None else list(joints), gripper=gripper),
        )

    def update_position(self, position_id: int, **changes: Any) -> dict:
        return self.request("PATCH", f"/positions/{position_id}", json=changes)

    def delete_position(self, position_id: int) -> Any:
        return self.request("DELETE", f"/positions/{position_id}")

    def goto(
        self, position_id: int, *, speed_percent: float | None = None, kind: str = "joint"
    ) -> Any:
        return self._post(
            f"/positions/{position_id}/goto", self._body(speed_percent=speed_percent, kind=kind)
        )

    def reorder_positions(self, ids) -> list[dict]:
        return self._post("/positions/reorder", {"ids": list(ids)})

    # --- programs -------------------------------------------------------------------------

    def programs(self) -> list[dict]:
        return self._get("/programs")

    def program(self, program_id: int) -> dict:
        return self._get(f"/programs/{program_id}")

    def find_program(self, name: str) -> dict | None:
        key = name.strip().lower()
        return next((p for p in self.programs() if p["name"].lower() == key), None)

    def create_program(self, name: str, steps: list[dict], loops: int = 1) -> dict:
        return self._post("/programs", {"name": name, "loops": loops, "steps": steps})

    def replace_program(
        self, program_id: int, name: str, steps: list[dict], loops: int = 1
    ) -> dict:
        return self.request(
            "PUT", f"/programs/{program_id}", json={"name": name, "loops": loops, "steps": steps}
        )

    def delete_program(self, program_id: int) -> Any:
        return self.request("DELETE", f"/programs/{program_id}")

    def run_program(
        self, program_id: int, loops: int | None = None, *, paused: bool = False
    ) -> dict:
        """Start a program; ``paused=True`` starts it paused at step 1 (then step_program)."""
        body = self._body(loops=loops, paused=paused or None)
        return self._post(f"/programs/{program_id}/run", body)

    def program_status(self) -> dict:
        return self._get("/program")

    def pause_program(self) -> dict:
        return self._post("/program/pause")

    def resume_program(self) -> dict:
        return self._post("/program/resume")

    def step_program(self) -> dict:
        return self._post("/program/step")

    def stop_program(self) -> dict:
        return self._post("/program/stop")

    def wait_program_done(self, timeout: float = 60.0) -> dict:
        """Wait for the running program to end; returns how it ended (``result`` etc.)."""
        status = _poll(
            lambda: (s := self.program_status())["program"] is None and s,
            timeout,
            "the program to finish",
        )
        return status["last"]

    def script(self, program_id: int) -> str:
        return self._get(f"/programs/{program_id}/script")

    def timeline(self, program_id: int, speed_percent: float | None = None) -> dict:
        """One pass of the program planned from the arm's pose: joints, gripper and TCP speed
        against time (``GET /programs/{id}/timeline``)."""
        return self.request("GET", f"/programs/{program_id}/timeline", speed_percent=speed_percent)

    # --- backup ---------------------------------------------------------------------------

    def export(self) -> dict:
        return self._get("/export")

    def import_data(self, data: dict, on_conflict: str = "error") -> dict:
        body = {
            "positions": data.get("positions", []),
            "programs": data.get("programs", []),
            "on_conflict": on_conflict,
        }
        return self._post("/import", body)
