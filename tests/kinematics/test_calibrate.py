"""Calibration: recovers a perturbed model from noisy synthetic measurements, reports
identifiability, and cross-validates so that fitting noise does not look like improvement."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

import kinematics
from kinematics import calibrate as cal
from kinematics.model import parse_robot
from kinematics.robot import RobotModel
from kinematics.robot_toml import robot_toml
from tests.support.robots import load_table2

# An identifiable set (the wrist-end trio dq5 / a5 / tool_d is not: see the rank test).
TRUE = {
    "dq1": 0.8, "dq2": -1.2, "dq3": 0.6, "dq4": 1.5,
    "a1": 0.7, "a2": 1.5, "d1": -0.9, "d4": -1.0, "tool_d": 2.0,
    "tx": 1.0, "ty": -2.0, "rx": 0.3, "ry": -0.4,
}  # fmt: skip
NOISE_MM = 0.5


@pytest.fixture(scope="module")
def robot():
    return kinematics.default_robot()


@pytest.fixture(scope="module")
def synthetic(robot):
    rng = np.random.default_rng(2024)
    q = cal.random_joints(robot, 80, rng)
    measured = cal.simulate_measurements(robot, q, TRUE, NOISE_MM, rng)
    return q, measured


def test_recovers_perturbed_parameters_within_confidence_bounds(robot, synthetic):
    q, measured = synthetic
    res = cal.calibrate(robot, q, measured, list(TRUE), folds=8)
    ident = res.identifiability
    assert ident.rank == ident.n_params == len(TRUE)
    assert ident.unidentifiable == ()
    assert np.isfinite(ident.condition) and ident.condition < 100
    truth = np.array([TRUE[n] for n in res.names])
    z = (res.values - truth) / res.std
    assert np.all(np.abs(res.values - truth) <= res.ci95 * 1.6), dict(
        zip(res.names, z, strict=True)
    )
    assert np.mean(np.abs(z) <= 1.96) >= 0.8  # about 95 % of them inside the 95 % interval
    assert res.std.max() < 0.5  # and the bounds are tight enough to mean something
    # noise estimate and errors: fitted ~ noise, cross-validated slightly above, nominal far off
    assert res.residual_sigma == pytest.approx(NOISE_MM, rel=0.15)
    assert res.rms_before > 5.0
    expected_3d = NOISE_MM * np.sqrt(3)
    assert 0.8 * expected_3d < res.rms_fit < res.rms_cv < 1.3 * expected_3d


def test_wrong_parameter_set_does_not_pass_for_a_good_fit(robot, synthetic):
    q, measured = synthetic
    res = cal.calibrate(robot, q, measured, ["offsets"], folds=8)
    assert res.rms_fit > 4 * NOISE_MM  # model error remains: sigma far above the noise
    assert res.residual_sigma > 2 * NOISE_MM


def test_redundant_parameters_are_reported_not_hidden(robot, synthetic):
    q, measured = synthetic
    res = cal.calibrate(robot, q, measured, ["offsets", "lengths", "base"], folds=4)
    ident = res.identifiability
    assert ident.n_params == 21 and ident.rank == 18
    assert not np.isfinite(ident.condition)
    text = " ".join(ident.unidentifiable)
    for name in ("dq1", "rz", "d1", "tz", "dq5", "a5"):
        assert name in text
    std = dict(zip(res.names, res.std, strict=True))
    assert np.isnan(std["rz"]) and np.isnan(std["tz"]) and np.isfinite(std["dq2"])
    assert res.rms_fit < 1.3 * NOISE_MM * np.sqrt(3)  # min-norm solution still fits


def test_overfitting_shows_in_cross_validation(robot):
    rng = np.random.default_rng(5)
    q = cal.random_joints(robot, 12, rng)
    measured = cal.simulate_measurements(robot, q, {}, 2.0, rng)  # nominal arm, 2 mm noise
    res = cal.calibrate(robot, q, measured, ["lengths"])  # 10 parameters, 36 coordinates
    assert res.cv_folds == 12
    assert res.rms_fit < res.rms_before < res.rms_cv


def test_table2_offsets_report(robot):
    q, actual, _ = load_table2()
    res = cal.calibrate(robot, q, actual, ["offsets"])
    assert res.cv_folds == 24 and res.identifiability.rank == 5
    assert res.rms_before == pytest.approx(4.5958, abs=1e-4)  # = verify's exact 3-D RMS
    assert res.rms_fit < res.rms_before < res.rms_cv  # the honest finding: nothing to gain
    assert np.all(np.abs(res.values) < res.ci95)  # no offset distinguishable from zero


def test_predict_applies_each_group(robot):
    q = np.array([[10.0, -20.0, 30.0, 15.0, -5.0], [-30.0, 10.0, 45.0, -20.0, 60.0]])
    base = robot.fk_batch(q)[:, :3, 3]
    np.testing.assert_allclose(cal.predict(robot, q, {}), base)
    shifted = cal.predict(robot, q, {"tx": 1.0, "ty": 2.0, "tz": 3.0})
    np.testing.assert_allclose(shifted - base, [[1.0, 2.0, 3.0]] * 2)
    np.testing.assert_allclose(
        cal.predict(robot, q, {"dq2": 1.5}),
        robot.fk_batch(q + np.array([0, 1.5, 0, 0, 0]))[:, :3, 3],
    )
    np.testing.assert_allclose(cal.predict(robot, q, {"d1": 2.5}), base + np.array([[0, 0, 2.5]]))
    turned = cal.predict(robot, q, {"rz": 90.0})
    np.testing.assert_allclose(turned[:, :2], np.c_[-base[:, 1], base[:, 0]], atol=1e-9)


def test_length_corrections_equal_a_rebuilt_model(robot):
    """The fit never rebuilds the model; its linear length terms must equal doing so."""
    rng = np.random.default_rng(3)
    q = cal.random_joints(robot, 30, rng)
    deltas = {n: float(rng.normal(0, 2.0)) for n, _ in cal.GROUPS["lengths"]}
    rebuilt = cal.with_lengths(robot, deltas).fk_batch(q)[:, :3, 3]
    np.testing.assert_allclose(cal.predict(robot, q, deltas), rebuilt, atol=1e-9)
    assert np.abs(rebuilt - robot.fk_batch(q)[:, :3, 3]).max() > 1.0  # the deltas do matter


def test_bad_requests(robot):
    q, actual, _ = load_table2()
    with pytest.raises(ValueError, match="unknown parameter"):
        cal.calibrate(robot, q, actual, ["offsets", "elbow"])
    with pytest.raises(ValueError, match="at least one"):
        cal.calibrate(robot, q, actual, [])
    with pytest.raises(ValueError, match="more than"):
        cal.calibrate(robot, q[:3], actual[:3], ["offsets", "lengths"])
    with pytest.raises(ValueError, match=r"need joints"):
        cal.calibrate(robot, q[:, :4], actual, ["offsets"])


@pytest.mark.parametrize("n_rows", [1, 7])
def test_jacobian_matches_brute_force_differences(robot, n_rows):
    rng = np.random.default_rng(11)
    q = cal.random_joints(robot, n_rows, rng)
    names = tuple(n for n, _ in cal.parameter_names(["offsets", "lengths", "base"]))
    x = rng.normal(0.0, 2.0, len(names))
    jac = cal._jacobian(robot, q, names, x)
    h = 1e-5
    brute = []
    for k in range(len(names)):
        e = np.zeros(len(names))
        e[k] = h
        plus = cal.predict(robot, q, dict(zip(names, x + e, strict=True)))
        minus = cal.predict(robot, q, dict(zip(names, x - e, strict=True)))
        brute.append(((plus - minus) / (2 * h)).ravel())
    assert jac.shape == (3 * n_rows, len(names))
    np.testing.assert_allclose(jac, np.column_stack(brute), atol=1e-6)


# ---------------------------------------------------------------- write-back


def test_robot_file_text_rebuilds_the_model_exactly():
    for robot in (
        kinematics.default_robot(),
        kinematics.load_robot(kinematics.ROBOTS_DIR / "thangs5_modified.toml"),
    ):
        text = robot_toml(robot, ["a header", "of two lines\nthe second split"])
        assert text.startswith("# a header\n# of two lines\n# the second split\n")
        assert parse_robot(tomllib.loads(text), factory=RobotModel) == robot


def test_calibrated_file_round_trip(robot, synthetic, tmp_path):
    q, measured = synthetic
    res = cal.calibrate(robot, q, measured, ["offsets", "lengths", "tx", "ry"], folds=4)
    calibrated = cal.calibrated_robot(robot, res.as_dict())
    header = cal.calibration_header(
        robot, res, robot_source="nominal.toml", data_source="rows.csv", n_rows=len(q)
    )
    path = tmp_path / "cal.toml"
    path.write_text(robot_toml(calibrated, header), encoding="utf-8")
    loaded = kinematics.load_robot(path)
    # the loaded file is the calibrated arm: its FK is the fit's prediction without the
    # base placement (tx, ry are not part of a robot file)
    arm_values = {n: v for n, v in res.as_dict().items() if n not in cal.BASE_NAMES}
    Q = cal.random_joints(robot, 200, np.random.default_rng(5))
    got = loaded.fk_batch(Q)[:, :3, 3]
    np.testing.assert_allclose(got, calibrated.fk_batch(Q)[:, :3, 3], rtol=0, atol=1e-9)
    np.testing.assert_allclose(got, cal.predict(robot, Q, arm_values), rtol=0, atol=1e-9)
    assert np.abs(got - robot.fk_batch(Q)[:, :3, 3]).max() > 1.0  # something did change
    text = path.read_text(encoding="utf-8")
    rms = f"{res.rms_before:.3f}, fitted {res.rms_fit:.3f}, cross-validated {res.rms_cv:.3f}"
    for needle in (
        "Nominal model: nominal.toml",
        f"to {len(q)} measured rows of rows.csv",
        f"3-D RMS error, mm: nominal {rms}",
        "joints[1].theta_offset: 90 -> ",
        "tool.d: 122.4 -> ",
        "Not written (the arm's placement",
    ):
        assert needle in text, needle
    assert "Warning" not in text  # this fit does improve the held-out error


def test_lengths_are_not_written_into_a_modified_table(synthetic):
    modified = kinematics.load_robot(kinematics.ROBOTS_DIR / "thangs5_modified.toml")
    with pytest.raises(ValueError, match="standard-convention"):
        cal.calibrated_robot(modified, {"a2": 1.0})
    moved = cal.calibrated_robot(modified, {"dq2": 1.5})  # offsets mean the same in both
    q = synthetic[0][:20]
    np.testing.assert_allclose(
        moved.fk_batch(q)[:, :3, 3], modified.fk_batch(q + np.array([0, 1.5, 0, 0, 0]))[:, :3, 3],
        rtol=0, atol=1e-9,
    )  # fmt: skip
