"""A real mosquitto on loopback: a free port, a generated password file (mosquitto_passwd)
and the lab ACL (app/lab/acl.py); killed and restarted on the same port for the tests of a
broker gone mid-run. Waits are on conditions, never fixed sleeps."""

from __future__ import annotations

import getpass
import secrets
import shutil
import signal
import socket
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

from app.lab.acl import acl_text

from .server import free_port, wait_for

MOSQUITTO = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
MOSQUITTO_PASSWD = shutil.which("mosquitto_passwd") or "/usr/bin/mosquitto_passwd"


@dataclass
class Broker:
    directory: Path
    port: int
    passwords: dict[str, str]
    proc: subprocess.Popen | None = None
    log: Path = field(init=False)

    def __post_init__(self) -> None:
        self.log = self.directory / "mosquitto.log"

    @property
    def url(self) -> str:
        return f"mqtt://127.0.0.1:{self.port}"

    def password_file(self, user: str) -> Path:
        """A file holding ``user``'s password (what ``--mqtt-password-file`` reads)."""
        path = self.directory / f"{user}.pw"
        if not path.exists():
            path.write_text(self.passwords[user] + "\n")
            path.chmod(0o600)
        return path

    def _accepting(self) -> bool:
        if self.proc is not None and self.proc.poll() is not None:
            raise RuntimeError(f"mosquitto exited:\n{self.output()}")
        with socket.socket() as s:
            s.settimeout(0.5)
            return s.connect_ex(("127.0.0.1", self.port)) == 0

    def start(self) -> None:
        out = open(self.log, "ab")  # noqa: SIM115 (the broker keeps it)
        self.proc = subprocess.Popen(
            [MOSQUITTO, "-c", str(self.directory / "mosquitto.conf")],
            stdout=out,
            stderr=subprocess.STDOUT,
        )
        out.close()
        wait_for(self._accepting, timeout=20, what="mosquitto accepting connections")

    def kill(self) -> None:
        """SIGKILL: no orderly goodbye, as a crashed broker or a pulled cable."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGKILL)
            self.proc.wait(timeout=10)

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)

    def output(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""


def start_broker(
    directory: Path,
    arms: list[str],
    *,
    labs: tuple[str, ...] = ("lab",),
    teachers: tuple[str, ...] = (),
    students: tuple[str, ...] = ("student",),
    extra_acl: str = "",
) -> Broker:
    """mosquitto with one account per arm (username = arm name) and the lab's accounts."""
    directory.mkdir(parents=True, exist_ok=True)
    users = [*arms, *labs, *teachers, *students]
    passwords = {u: secrets.token_urlsafe(12) for u in users}
    pwfile = directory / "passwd"
    pwfile.write_text("")
    for user, password in passwords.items():
        subprocess.run([MOSQUITTO_PASSWD, "-b", str(pwfile), user, password], check=True)
    acl = directory / "acl"
    acl.write_text(
        acl_text(arms, labs=labs, teachers=teachers, students=students) + "\n" + extra_acl
    )
    port = free_port()
    (directory / "mosquitto.conf").write_text(
        "\n".join(
            [
                f"listener {port} 127.0.0.1",
                # as root it would switch to user mosquitto, who cannot read the test's files
                f"user {getpass.getuser()}",
                "allow_anonymous false",
                f"password_file {pwfile}",
                f"acl_file {acl}",
                "persistence false",
                "log_dest stdout",
                "log_type error",
                "log_type warning",
                "log_type notice",
                "max_queued_messages 10000",
                "",
            ]
        )
    )
    broker = Broker(directory, port, passwords)
    broker.start()
    return broker
