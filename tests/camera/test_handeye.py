"""Calibration from 30 rendered poses with injected servo-horn offsets, the sheet's placement
and the cube's mount unknown and estimated alongside (issue 25 floor)."""

from __future__ import annotations

import numpy as np

from app.camera import locate
from kinematics import calibrate, verify
from kinematics.camera import handeye, poses
from tests.camera import scenes


def test_horn_offsets_sheet_and_mount_from_30_photos():
    shots = scenes.arm_shots(
        30, dq=scenes.HORNS_DEG, sheet=scenes.SHEET_TRUE, mount=scenes.MOUNT_TRUE, seed=5
    )
    found = [locate.locate(scenes.TARGETS, scenes.TRUE_CAMERA, s.jpeg) for s in shots]
    q = np.array([s.q for s in shots])
    T_sc = np.array([f.T_sheet_cube for f in found])
    # the noise floor: the photos' own TCP error with the true placements
    tcp_true_place = handeye.tcp_in_base(T_sc, scenes.SHEET_TRUE, scenes.MOUNT_TRUE)
    truth = np.array([s.tcp_true for s in shots])
    floor = float(np.sqrt(np.mean(np.sum((tcp_true_place - truth) ** 2, axis=1))))

    place = handeye.placement_from_targets(scenes.TARGETS)
    fit = handeye.fit(scenes.ROBOT, q, T_sc, place)
    err = fit.offsets_deg - scenes.HORNS_DEG
    model = scenes.ROBOT.fk_batch(q + fit.offsets_deg)[:, :3, 3]
    rms_fit = float(np.sqrt(np.mean(np.sum((fit.tcp_measured - model) ** 2, axis=1))))
    before = verify.verify(scenes.ROBOT, q, fit.tcp_measured)
    cal = calibrate.calibrate(scenes.ROBOT, q, fit.tcp_measured, ("offsets",))
    sheet_off = poses.difference(fit.sheet_base, scenes.SHEET_TRUE)
    mount_off = poses.difference(fit.tcp_cube, scenes.MOUNT_TRUE)
    print(
        f"fitted dq {np.round(fit.offsets_deg, 3).tolist()} (true {scenes.HORNS_DEG.tolist()}), "
        f"errors {np.round(err, 3).tolist()} deg; sheet off by {sheet_off[0]:.2f} mm "
        f"{sheet_off[1]:.2f} deg, mount by {mount_off[0]:.2f} mm {mount_off[1]:.2f} deg; "
        f"RMS nominal {before.distance_stats.rms:.2f} mm, fitted {rms_fit:.3f} mm, noise floor "
        f"{floor:.3f} mm (ratio {rms_fit / floor:.2f}); calibrate: fit {cal.rms_fit:.3f}, "
        f"leave-one-out {cal.rms_cv:.3f} mm, dq {np.round(cal.values, 2).tolist()}"
    )
    assert np.all(np.abs(err) <= 0.5), err
    assert rms_fit <= 1.2 * floor
    assert before.distance_stats.rms > 3 * rms_fit  # the offsets were there to find
    assert np.all(np.abs(cal.values - scenes.HORNS_DEG) <= 0.5)
    assert sheet_off[0] < 2.0 and mount_off[0] < 2.0
    assert fit.suspects() == []


def test_a_misread_photo_is_named_for_a_retake():
    shots = scenes.arm_shots(12, dq=scenes.HORNS_DEG, seed=9)
    q = np.array([s.q for s in shots])
    T_sc = np.array([s.T_sheet_cube for s in shots])  # the truth, as a perfect camera saw it
    T_sc[7] = T_sc[7] @ poses.transform((0, 0, 0), (0, 0, 15.0))  # one photo 15 mm off
    fit = handeye.fit(scenes.ROBOT, q, T_sc, handeye.placement_from_targets(scenes.TARGETS))
    assert fit.suspects() == [7]


def test_the_fitted_offsets_become_trims_that_cancel_them():
    trims = handeye.trims_us(scenes.ROBOT, scenes.HORNS_DEG)
    for j, dq, t in zip(scenes.ROBOT.joints, scenes.HORNS_DEG, trims, strict=True):
        s = j.servo
        # the pulse of q with the trim is the pulse of q - dq without it: the horn's error out
        assert abs(s.raw_pulse_us(10.0, t) - s.raw_pulse_us(10.0 - dq)) <= 0.5 * s.us_per_deg / 10
