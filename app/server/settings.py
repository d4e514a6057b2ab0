"""Server settings: one frozen dataclass built by ``armpendant serve`` (or by tests)."""

from __future__ import annotations

import ipaddress
import secrets
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from kinematics.keepout import Zones

if TYPE_CHECKING:
    from app.lab.config import MqttConfig


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``; anything else needs a token."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class Settings:
    serial: str = "sim"
    baud: int = 115200
    host: str = "127.0.0.1"
    port: int = 8000
    data_dir: Path | None = None
    robot_file: Path | None = None
    token: str | None = None  # None: generated when the host is not loopback
    viewer: bool = True
    viser_port: int = 0  # 0: a free port, read back from viser (one pendant per arm)
    cors_origins: tuple[str, ...] = ()  # closed by default
    allow_hosts: tuple[str, ...] = ()  # Host names accepted besides localhost and IP addresses
    state_hz: float = 50.0
    deadman_s: float = 0.5  # hold-to-jog: no heartbeat for this long stops the arm
    jog_fraction: float = 0.25  # jog joint speed: at most this share of each joint's max speed
    jog_tcp_max_mm_s: float = 250.0  # manual reduced-speed limit
    linear_max_mm_s: float = 250.0  # TCP speed of a straight-line move at 100 % override
    linear_max_mm_s2: float = 1000.0
    ease_percent: float = 20.0  # the first move after power-up confirm runs at most this fast
    default_speed_percent: int = 50
    control_grace_s: float = 10.0  # control of a client with no socket and no request: released
    keepout: Zones | None = None  # keep-out zones; None: the robot file's [keepout] section
    mqtt: MqttConfig | None = None  # the lab bridge (serve --mqtt); None: off

    @property
    def token_required(self) -> bool:
        return not is_loopback(self.host)

    def with_token(self) -> Settings:
        """A copy carrying a generated token when one is needed and none was given."""
        if self.token or not self.token_required:
            return self
        return replace(self, token=secrets.token_urlsafe(18))

    @property
    def stream_hz(self) -> float:
        """Setpoint rate on the serial line: 50 Hz on USB, 20 Hz on a 9600-baud Bluetooth link."""
        return 50.0 if self.baud >= 38400 else 20.0
