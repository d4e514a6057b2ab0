"""The kinematics subcommands through the real entry point (app.cli.main and the installed
``armpendant`` script)."""

from __future__ import annotations

import json
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yourdfpy

import kinematics
from app.cli import main
from kinematics import calibrate as cal
from tests.conftest import DATA, REPO

TABLE2 = str(DATA / "table2.csv")
ARMPENDANT = str(REPO / ".venv" / "bin" / "armpendant")


def run(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def robot():
    return kinematics.default_robot()


# ---------------------------------------------------------------- fk


def test_fk_json_through_installed_script(robot):
    q = ["36", "23", "-36", "19", "12"]
    proc = subprocess.run(
        [ARMPENDANT, "fk", *q, "--json"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert set(data) == {"position", "ypr"}
    position, ypr = robot.pose([float(v) for v in q])
    np.testing.assert_allclose(data["position"], position, atol=1e-9)
    np.testing.assert_allclose(data["ypr"], ypr, atol=1e-9)
    np.testing.assert_allclose(data["position"], [172, 110, 181], atol=1.0)  # paper Table 2


def test_fk_text(capsys):
    code, out, _ = run(capsys, "fk", "0", "0", "0", "0", "0")
    assert code == 0
    assert "x   256.0" in out and "z   226.0" in out and "yaw" in out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["fk", "1", "2", "3", "4"], "expected 5 numbers (joint angles Q1 Q2 Q3 Q4 Q5"),
        (["fk", "1", "2", "3", "4", "5", "6"], "got 6"),
        (["fk"], "got 0"),
        (["fk", "1", "two", "3", "4", "5"], "'two' is not a number"),
        (["fk", "1", "nan", "3", "4", "5"], "not a finite number"),
        (["fk", "0", "75", "0", "0", "0"], "joint 2 (shoulder): 75.00 deg is outside"),
        (["fk", "0", "0", "0", "0", "0", "--robot", "/nonexistent.toml"], "not found"),
    ],
)
def test_fk_bad_input_exits_2(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert needle in err
    assert out == ""


def test_fk_bad_input_through_installed_script():
    proc = subprocess.run(
        [ARMPENDANT, "fk", "0", "0", "0", "0", "100"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2
    assert "joint 5 (wrist_pitch)" in proc.stderr and proc.stdout == ""


# ---------------------------------------------------------------- ik


def test_ik_json_round_trip(capsys, robot):
    q = [20.0, -10.0, 25.0, 10.0, 10.0]
    target = robot.position(q)
    code, out, err = run(capsys, "ik", *map(str, target), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert set(data) == {"reachable", "solutions"}
    assert data["reachable"] is True and data["solutions"]
    for sol in data["solutions"]:
        assert len(sol) == 5 and robot.within_limits(sol)
        np.testing.assert_allclose(robot.position(sol), target, atol=1e-3)


def test_ik_with_approach_and_pitch(capsys, robot):
    q = [20.0, -10.0, 25.0, 0.0, 10.0]
    pose = robot.fk(q)
    target, approach = pose[:3, 3], pose[:3, 2]
    # the approach is given unnormalised: the CLI normalises it
    argv = ["ik", *map(str, target), "--approach", *(str(3 * a) for a in approach)]
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    sols = json.loads(out)["solutions"]
    assert any(np.allclose(s, q, atol=1e-6) for s in sols)
    for s in sols:
        np.testing.assert_allclose(robot.fk(s)[:3, 2], approach, atol=1e-6)
    code, out, _ = run(capsys, *argv)
    assert code == 0 and out.startswith("reachable: ") and "|FK - target|" in out
    pitch = robot.tool_pitch(q)
    code, out, _ = run(capsys, "ik", *map(str, target), "--pitch", str(pitch), "--json")
    assert code == 0
    for s in json.loads(out)["solutions"]:
        assert robot.tool_pitch(s) == pytest.approx(pitch, abs=1e-6)


def test_ik_unreachable(capsys):
    code, out, _ = run(capsys, "ik", "2000", "0", "0", "--json")
    assert code == 1
    assert json.loads(out) == {"reachable": False, "solutions": []}
    code, out, _ = run(capsys, "ik", "2000", "0", "0")
    assert code == 1 and out.startswith("unreachable")


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["ik", "1", "2"], "expected 3 numbers (TCP position X Y Z, mm), got 2"),
        (["ik", "1", "2", "3", "--near", "0", "0"], "--near: expected 5 arguments"),
        (["ik", "1", "2", "x"], "'x' is not a number"),
        (["ik", "1", "2", "3", "--pitch", "10", "--approach", "0", "0", "1"], "not allowed"),
        (["ik", "1", "2", "3", "--approach", "0", "0", "0"], "non-zero"),
        (["ik", "1", "2", "3", "--near", "0", "0", "0", "0", "500"], "outside"),
    ],
)
def test_ik_bad_input_exits_2(capsys, argv, needle):
    code, _, err = run(capsys, *argv)
    assert code == 2 and needle in err


# ---------------------------------------------------------------- verify


def test_verify_table2_text_and_plot(capsys, tmp_path):
    svg = tmp_path / "fig8.svg"
    code, out, err = run(capsys, "verify", TABLE2, "--plot", str(svg))
    assert code == 0, err
    # the first row as the paper prints it: actual 250 0 221, model 256 0 226, deviation 6 0 5
    first = next(line for line in out.splitlines() if line.lstrip().startswith("1 "))
    assert first.split("|")[1].split() == ["250", "0", "221"]
    assert first.split("|")[2].split() == ["256", "0", "226"]
    assert first.split("|")[3].split() == ["6", "0", "5"]
    assert "paper: worst bucket difference 1 row(s)" in out
    assert "X     paper           10       8       6       0" in out
    root = ET.parse(svg).getroot()  # well-formed SVG
    assert root.tag.endswith("svg")
    assert len(root.findall(".//{http://www.w3.org/2000/svg}rect")) > 24 * 3


def test_verify_json_conventions_and_source(capsys):
    code, out, _ = run(capsys, "verify", TABLE2, "--json", "--convention", "exact")
    assert code == 0
    data = json.loads(out)
    assert data["convention"] == "exact" and data["other"]["convention"] == "paper"
    assert data["buckets"] == {"x": [8, 12, 4, 0], "y": [7, 10, 3, 3], "z": [15, 7, 2, 0]}
    assert data["undefined"]["y"] == 1
    assert data["rows"][0]["percent"][1] is None  # NaN -> null
    assert data["distance"]["rms"] == pytest.approx(4.5958, abs=1e-4)
    assert max(data["file_model_max_difference"]) < 1.0
    code, out, _ = run(capsys, "verify", TABLE2, "--json", "--source", "file")
    data = json.loads(out)
    assert data["buckets"] == {"x": [9, 9, 6, 0], "y": [9, 8, 6, 1], "z": [15, 5, 4, 0]}
    assert max(abs(d) for v in data["row_differences"].values() for d in v) <= 1


def _csv(tmp_path, text: str) -> str:
    path = tmp_path / "t.csv"
    path.write_text(text)
    return str(path)


HEADER = "q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,actual_x_mm,actual_y_mm,actual_z_mm\n"


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("q1_deg,q2_deg\n1,2\n", "missing column(s) q3_deg"),
        (HEADER + "0,0,0,0,0,250,0,221\n0,0,x,0,0,1,2,3\n", "line 3, column q3_deg: 'x'"),
        (HEADER + "0,0,0,0,0,250,0,\n", "column actual_z_mm: '' is not a number"),
        (HEADER, "no data rows"),
        (HEADER + "0,0,0,0,95,250,0,221\n", "data row 1: joint 5"),
    ],
)
def test_verify_bad_csv_exits_2(capsys, tmp_path, body, needle):
    code, out, err = run(capsys, "verify", _csv(tmp_path, body))
    assert code == 2 and needle in err and out == ""


def test_verify_missing_file_and_model_source(capsys, tmp_path):
    code, _, err = run(capsys, "verify", str(tmp_path / "nope.csv"))
    assert code == 2 and "cannot read" in err
    code, _, err = run(capsys, "verify", TABLE2, "--plot", str(tmp_path / "fig.png"))
    assert code == 2 and "ending in .svg" in err and not (tmp_path / "fig.png").exists()
    path = _csv(tmp_path, HEADER + "0,0,0,0,0,250,0,221\n")
    code, _, err = run(capsys, "verify", path, "--source", "file")
    assert code == 2 and "model_x_mm" in err
    code, out, _ = run(capsys, "verify", path)
    assert code == 0 and "1 rows" in out


# ---------------------------------------------------------------- calibrate


def test_calibrate_table2_json(capsys):
    code, out, err = run(capsys, "calibrate", TABLE2, "--params", "offsets,tz", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert [p["name"] for p in data["params"]] == ["dq1", "dq2", "dq3", "dq4", "dq5", "tz"]
    assert data["rank"] == 6 and data["cv_folds"] == 24
    assert data["rms_fit"] < data["rms_before"] < data["rms_cv"]


def test_calibrate_text_reports_cv_next_to_fit(capsys):
    code, out, _ = run(capsys, "calibrate", TABLE2, "--params", "offsets,base", "--folds", "6")
    assert code == 0
    assert "6-fold cross-validation" in out
    assert "rank 10 of 11" in out and "not identifiable" in out
    assert "fitted, cross-validated" in out and "verdict: no held-out improvement" in out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--params", "offsets,elbow"], "unknown parameter 'elbow'"),
        (["--folds", "1"], "--folds must be between 2"),
        (["--folds", "99"], "--folds must be between 2"),
        (["--params", "offsets,lengths,base", "--folds", "2"], ""),  # fine: 21 < 36 coordinates
    ],
)
def test_calibrate_arguments(capsys, argv, needle):
    code, _, err = run(capsys, "calibrate", TABLE2, *argv)
    if needle:
        assert code == 2 and needle in err
    else:
        assert code == 0, err


def _armpendant(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [ARMPENDANT, *argv], capture_output=True, text=True, timeout=120, check=False
    )


def test_calibrate_write_end_to_end(tmp_path, robot):
    out = tmp_path / "calibrated.toml"
    proc = _armpendant(
        "calibrate", TABLE2, "--params", "offsets,lengths,tz", "--folds", "4", "--json",
        "--write", str(out),
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["written"] == str(out)
    values = {p["name"]: p["value"] for p in data["params"]}
    loaded = kinematics.load_robot(out)
    # the written arm is the fitted one: FK = the fit's prediction without tz (the placement)
    arm = {n: v for n, v in values.items() if n != "tz"}
    q = np.random.default_rng(3).uniform(
        [j.min_deg for j in robot.joints], [j.max_deg for j in robot.joints], (100, 5)
    )
    np.testing.assert_allclose(
        loaded.fk_batch(q)[:, :3, 3], cal.predict(robot, q, arm), rtol=0, atol=1e-9
    )
    header = out.read_text(encoding="utf-8").split("\nname = ")[0]
    assert f"measured rows of {TABLE2}" in header
    assert f"nominal {data['rms_before']:.3f}, fitted {data['rms_fit']:.3f}" in header
    assert "tz " in header.split("Not written")[1]
    # and the CLI itself reads it back
    proc = _armpendant("fk", "--robot", str(out), "--json", "10", "20", "30", "40", "50")
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_allclose(
        json.loads(proc.stdout)["position"], cal.predict(robot, [[10, 20, 30, 40, 50]], arm)[0],
        rtol=0, atol=1e-6,
    )  # fmt: skip


def test_calibrate_write_never_overwrites_the_input_robot_file(tmp_path):
    source = tmp_path / "arm.toml"
    original = kinematics.DEFAULT_ROBOT_FILE.read_bytes()
    source.write_bytes(original)
    argv = ["calibrate", TABLE2, "--robot", str(source), "--write", str(source)]
    proc = _armpendant(*argv)
    assert proc.returncode == 2 and "input robot file" in proc.stderr
    assert source.read_bytes() == original
    # the same file under another name is still the input file
    proc = _armpendant(*argv[:-1], str(tmp_path / "." / "arm.toml"))
    assert proc.returncode == 2 and source.read_bytes() == original
    proc = _armpendant(*argv, "--force")
    assert proc.returncode == 0, proc.stderr
    assert "written to" in proc.stdout and source.read_bytes() != original
    assert kinematics.load_robot(source).joints[1].theta_offset != 90.0
    assert not list(tmp_path.glob(".*.tmp"))


def test_calibrate_write_protects_the_default_robot_file(capsys, tmp_path, monkeypatch):
    # without --robot the input is the shipped file: pointed at a copy, so that a failure of
    # this test cannot damage the checkout
    shipped = tmp_path / "thangs5.toml"
    original = kinematics.DEFAULT_ROBOT_FILE.read_bytes()
    shipped.write_bytes(original)
    monkeypatch.setattr(kinematics, "DEFAULT_ROBOT_FILE", shipped)
    monkeypatch.setattr(kinematics.robot, "DEFAULT_ROBOT_FILE", shipped)
    code, _, err = run(capsys, "calibrate", TABLE2, "--write", str(shipped))
    assert code == 2 and "--force" in err
    assert shipped.read_bytes() == original
    code, out, err = run(capsys, "calibrate", TABLE2, "--write", str(tmp_path / "new.toml"))
    assert code == 0 and "written to" in out, err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--params", "base"], "only the base placement"),
        (["--params", "lengths", "--robot", str(kinematics.ROBOTS_DIR / "thangs5_modified.toml")],
         "standard-convention"),
    ],
)  # fmt: skip
def test_calibrate_write_refusals(capsys, tmp_path, argv, needle):
    out = tmp_path / "out.toml"
    code, _, err = run(capsys, "calibrate", TABLE2, *argv, "--write", str(out))
    assert code == 2 and needle in err
    assert not out.exists()


# ---------------------------------------------------------------- urdf


def test_urdf_to_file_and_stdout(capsys, tmp_path, robot):
    path = tmp_path / "arm.urdf"
    code, out, _ = run(capsys, "urdf", "-o", str(path))
    assert code == 0 and str(path) in out
    urdf = yourdfpy.URDF.load(str(path))
    q = np.array([30.0, -20.0, 40.0, 10.0, -60.0])
    urdf.update_cfg(np.radians(q))
    np.testing.assert_allclose(
        urdf.get_transform("tcp")[:3, 3] * 1000, robot.position(q), atol=1e-6
    )
    code, out, _ = run(capsys, "urdf")
    assert code == 0 and out.startswith("<?xml") and out == path.read_text()
    code, _, err = run(capsys, "urdf", "-o", str(tmp_path / "no" / "such" / "dir.urdf"))
    assert code == 2 and "cannot write" in err


# ---------------------------------------------------------------- ik as serve solves


def test_ik_honours_the_table_keep_out_and_names_it(capsys, tmp_path):
    """A TCP 20 mm under the table top is refused as serve refuses it: the keep-out named."""
    code, out, _ = run(capsys, "ik", "250", "0", "-20", "--data", str(tmp_path))
    assert code == 1
    assert "unreachable" in out and "below the table" in out and "z = 0 mm" in out
    code, out, _ = run(capsys, "ik", "250", "0", "-20", "--data", str(tmp_path), "--json")
    assert code == 1 and json.loads(out)["solutions"] == []


def test_ik_keepout_file_as_serve_takes_it(capsys, tmp_path):
    """serve's --keepout: a file turning the table off makes the same target reachable; a box
    over the target refuses it, by the box's name."""
    off = tmp_path / "off.toml"
    off.write_text("[keepout]\ntable = false\n")
    code, out, _ = run(capsys, "ik", "250", "0", "-20", "--keepout", str(off), "--json")
    assert code == 0 and json.loads(out)["solutions"]
    box = tmp_path / "box.toml"
    box.write_text(
        '[keepout]\ntable = false\n[[keepout.boxes]]\nname = "fixture"\n'
        "min = [200.0, -50.0, 50.0]\nmax = [300.0, 50.0, 150.0]\n"
    )
    code, out, _ = run(capsys, "ik", "250", "0", "100", "--keepout", str(box))
    assert code == 1 and "'fixture'" in out
    bad = tmp_path / "bad.toml"
    bad.write_text("[keepout]\ntable_z = 'low'\n")
    code, _out, err = run(capsys, "ik", "250", "0", "100", "--keepout", str(bad))
    assert code == 2 and "--keepout" in err


def test_ik_uses_the_data_directory_bring_up_limits(capsys, tmp_path, robot):
    """The limits a bring-up captured (robot_overlay.json in serve's data directory) bound
    the CLI's solutions as they bound the server's."""
    q = [30.0, 10.0, 20.0, 0.0, 0.0]
    target = robot.position(q)
    code, out, _ = run(capsys, "ik", *map(str, target), "--data", str(tmp_path), "--json")
    assert code == 0 and any(abs(s[0] - 30.0) < 1e-6 for s in json.loads(out)["solutions"])
    limits = [[-90.0, 20.0], None, None, None, None]
    (tmp_path / "robot_overlay.json").write_text(json.dumps({"version": 1, "limits": limits}))
    code, out, _ = run(capsys, "ik", *map(str, target), "--data", str(tmp_path), "--json")
    sols = json.loads(out)["solutions"]
    assert all(s[0] <= 20.0 + 1e-9 for s in sols)
    assert code == (0 if sols else 1)
