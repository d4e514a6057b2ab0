"""One server per data directory: a second ``armpendant serve`` on the same ``--data`` refuses
to start and names the holder; the lock dies with its process (a crash never blocks a restart)."""

from __future__ import annotations

import subprocess
import sys

import httpx
import pytest

from tests.support.server import REPO, free_port, wait_for


def _serve(data, port: int) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "app", "serve", "--serial", "sim", "--no-viewer"]
    cmd += ["--port", str(port), "--data", str(data)]
    return subprocess.Popen(
        cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


def _up(port: int) -> bool:
    try:
        return httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=1.0).status_code == 200
    except httpx.HTTPError:
        return False


def test_a_second_server_on_the_same_data_refuses_to_start(server_factory, tmp_path):
    data = tmp_path / "data"
    first = server_factory(data=data)
    port = free_port()
    second = _serve(data, port)
    try:
        # it must exit by itself; serving instead is the old behaviour (two servers, one store)
        wait_for(
            lambda: second.poll() is not None or (_up(port) and "serving"),
            timeout=60,
            what="the second server to exit",
        )
        assert second.poll() is not None, "a second server runs on the same data directory"
        _out, err = second.communicate(timeout=10)
    finally:
        if second.poll() is None:
            second.kill()
            second.wait(timeout=10)
    assert second.returncode != 0
    assert f"PID {first.proc.pid}" in err and f"port {first.port}" in err, err
    assert str(data.resolve()) in err and "--data" in err
    assert "Traceback" not in err
    assert first.state()["link"]["status"] == "connected"  # the first one serves on


def test_the_lock_dies_with_its_process(server_factory, tmp_path):
    data = tmp_path / "data"
    first = server_factory(data=data)
    first.proc.kill()  # a crash: no clean shutdown, the lock file stays behind
    first.proc.wait(timeout=10)
    assert (data / "armpendant.lock").exists()
    again = server_factory(data=data)
    assert again.state()["link"]["status"] == "connected"
    assert str(again.proc.pid) in (data / "armpendant.lock").read_text()


def test_other_data_directories_are_independent(server_factory, tmp_path):
    a = server_factory(data=tmp_path / "a")
    b = server_factory(data=tmp_path / "b")
    assert a.state()["link"]["status"] == b.state()["link"]["status"] == "connected"


@pytest.mark.parametrize("holder", [{"port": 8123}, {}])
def test_lock_message_names_the_holder(tmp_path, holder):
    code = (
        "import sys, time; from app.paths import lock_data_dir;"
        f"lock_data_dir(sys.argv[1], **{holder!r}); print('locked', flush=True); time.sleep(60)"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, str(tmp_path)], cwd=REPO, stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == "locked"
        from app.paths import DataDirLocked, lock_data_dir

        with pytest.raises(DataDirLocked) as exc:
            lock_data_dir(tmp_path)
        assert f"PID {proc.pid}" in str(exc.value)
        assert ("port 8123" in str(exc.value)) is bool(holder)
    finally:
        proc.kill()
        proc.wait(timeout=10)
