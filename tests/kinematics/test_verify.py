"""Verification statistics: the paper's Table 2 deviations and Fig. 8 buckets from table2.csv."""

from __future__ import annotations

import numpy as np
import pytest

import kinematics
from kinematics import verify as ver
from tests.support.robots import load_table2

# Paper Table 2, last column "Deviation (mm) [x,y,z]", typed in from the paper's text.
# One entry contradicts the paper's own columns: row 19 x is printed 2 but 187 - 183 = 4.
PAPER_DEVIATIONS = np.array(
    [
        [6, 0, 5], [2, 0, 4], [6, 4, 2], [4, 1, 5], [5, 1, 4], [2, 4, 1], [0, 2, 6], [0, 4, 3],
        [2, 3, 1], [0, 3, 3], [1, 4, 2], [2, 0, 4], [5, 2, 1], [3, 1, 0], [1, 0, 2], [3, 0, 1],
        [1, 2, 2], [3, 2, 3], [2, 2, 1], [3, 2, 3], [1, 1, 1], [3, 1, 2], [0, 1, 1], [2, 2, 2],
    ]
)  # fmt: skip


@pytest.fixture(scope="module")
def robot():
    return kinematics.default_robot()


PAPER_TYPO = (18, 0)


def test_paper_convention_on_paper_model_reproduces_table2_deviations_exactly():
    q, actual, model = load_table2()
    rep = ver.compare_positions(actual, model, ver.PAPER, joints=q)
    wrong = np.argwhere(np.abs(rep.deviation) != PAPER_DEVIATIONS)
    assert [tuple(w) for w in wrong] == [PAPER_TYPO]
    assert rep.deviation[PAPER_TYPO] == 187 - 183
    # the paper's quoted maxima: Y 3.2 %, Z 2.4 % (its X figure, 3.3 %, is not in its own table)
    assert np.nanmax(rep.percent, axis=0).tolist() == [2.7, 3.2, 2.4]
    assert np.abs(ver.row_differences(rep)).max() <= 1


def test_our_fk_in_paper_convention_matches_table2_and_fig8(robot):
    q, actual, model = load_table2()
    rep = ver.verify(robot, q, actual, ver.PAPER)
    # whole-mm model positions: the file's model column, except where our FK lies just below
    # an integer that the paper's model reached (5 cells, each 0.03-0.05 mm under)
    diff = rep.model - model
    assert np.count_nonzero(diff) == 5 and set(np.unique(diff)) == {-1.0, 0.0}
    wrong = np.abs(np.abs(rep.deviation) - PAPER_DEVIATIONS)
    wrong[PAPER_TYPO] = 0
    assert np.count_nonzero(wrong) == 5 and wrong.max() == 1
    # Fig. 8 within one row in every bucket
    assert np.abs(ver.row_differences(rep)).max() <= 1
    assert rep.buckets.tolist() == [[10, 8, 6, 0], [9, 8, 5, 2], [14, 6, 4, 0]]
    assert rep.buckets.sum(axis=1).tolist() == [24, 24, 24]


def test_exact_convention_figures(robot):
    q, actual, _ = load_table2()
    rep = ver.verify(robot, q, actual, ver.EXACT)
    assert rep.buckets.tolist() == [[8, 12, 4, 0], [7, 10, 3, 3], [15, 7, 2, 0]]
    assert rep.undefined.tolist() == [0, 1, 0]  # y at q = 0: model 0.2 mm, no meaningful %
    assert rep.distance_stats.rms == pytest.approx(4.5958, abs=1e-4)
    assert rep.distance_stats.max_abs == pytest.approx(7.9425, abs=1e-4)
    assert [round(s.rms, 3) for s in rep.axis_stats] == [2.944, 2.182, 2.774]
    np.testing.assert_allclose(rep.model, robot.fk_batch(q)[:, :3, 3])


def test_verify_leaves_its_inputs_alone(robot):
    q = np.array([[10.0, -20.0, 30.0, 15.0, -5.0]])
    measured = robot.fk_batch(q.copy())[:, :3, 3] + 1.0
    rep = ver.verify(robot, q, measured)
    assert q.tolist() == [[10.0, -20.0, 30.0, 15.0, -5.0]]
    assert rep.joints.tolist() == q.tolist()
    np.testing.assert_allclose(rep.deviation, [[1.0, 1.0, 1.0]])


def test_statistics_by_hand():
    measured = np.array([[100.0, 0.0, 50.0], [200.0, 0.5, -100.0]])
    model = np.array([[99.0, 0.0, 51.0], [196.0, 0.0, -100.0]])
    rep = ver.compare_positions(measured, model)
    np.testing.assert_array_equal(rep.deviation, [[1, 0, -1], [4, 0.5, 0]])
    # x: 1/99 = 1.01 %, 4/196 = 2.04 %; y: 0 % then undefined (|model| < 1 mm); z: 1/51, 0
    assert rep.buckets.tolist() == [[0, 1, 1, 0], [1, 0, 0, 0], [1, 1, 0, 0]]
    assert rep.undefined.tolist() == [0, 1, 0]
    x = rep.axis_stats[0]
    assert (x.mean, x.mean_abs, x.max_abs) == (2.5, 2.5, 4.0)
    assert x.rms == pytest.approx(np.sqrt(8.5))
    np.testing.assert_allclose(rep.distance, [np.sqrt(2), np.sqrt(16.25)])
    assert rep.distance_stats.max_abs == pytest.approx(np.sqrt(16.25))


@pytest.mark.parametrize(("upper_inclusive", "expected"), [(False, 1), (True, 0)])
def test_bucket_edge_belongs_to_one_side(upper_inclusive, expected):
    counts = ver.bucket_counts(np.array([[1.0], [np.nan]]), upper_inclusive)
    assert counts.tolist()[0][expected] == 1 and counts.sum() == 1


def test_measured_reference_and_rounding():
    conv = ver.Convention("t", reference="measured", model_rounding="round", percent_decimals=0)
    rep = ver.compare_positions([[100.0, 10.0, 10.0]], [[97.6, 10.2, 10.0]], conv)
    np.testing.assert_array_equal(rep.model, [[98.0, 10.0, 10.0]])
    assert rep.percent.tolist() == [[2.0, 0.0, 0.0]]


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="shape"):
        ver.compare_positions(np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="differ"):
        ver.compare_positions(np.zeros((3, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        ver.compare_positions([[np.nan, 0, 0]], [[0, 0, 0]])
    with pytest.raises(ValueError, match="no rows"):
        ver.compare_positions(np.zeros((0, 3)), np.zeros((0, 3)))


def test_expected_rows_of_fig8():
    assert [ver.expected_rows(ver.PAPER_FIG8[a], 24).tolist() for a in "xyz"] == [
        [9, 9, 5, 1], [9, 8, 6, 1], [14, 6, 4, 0],
    ]  # fmt: skip
