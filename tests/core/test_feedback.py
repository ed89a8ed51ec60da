"""Backseat Driver feedback: the paper's procedure, its edge cases and its errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from backseat.feedback import (
    AUTHORS_VARIANT,
    FeedbackArray,
    FeedbackError,
    aggregate_corrections,
    axis_to_degrees,
    compute_feedback,
    disagreement,
    shape_feedback,
)

thetas = st.floats(-1.0, 1.0, allow_nan=False)
corrs = st.floats(-40.0, 40.0, allow_nan=False)


def test_worked_examples():
    # normalizer = max |c| = 20 deg
    f = compute_feedback([0.2, 0.2, 0.2, -0.3, 0.1], [10.0, -10.0, -4.0, -20.0, 0.0])
    np.testing.assert_allclose(f, [0.5, -0.5, 0.8, 0.0, 1.0], atol=1e-6)
    assert isinstance(f, FeedbackArray)
    assert f.normalizer_deg == {"*": 20.0}
    assert f.params["eps_deg"] == 5.0 and f.params["normalize"] == "max"


def test_theta_zero_is_its_own_sign():
    # at theta == 0 a correction beyond eps disagrees with theta: negative
    f = compute_feedback([0.0, 0.0, 0.0], [10.0, -10.0, 3.0])
    np.testing.assert_allclose(f, [-1.0, -1.0, 0.7], atol=1e-6)


def test_all_zero_corrections_give_one_without_dividing_by_zero():
    with np.errstate(all="raise"):
        f = compute_feedback([0.1, -0.5, 0.0], [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(f, [1.0, 1.0, 1.0])
    assert f.normalizer_deg == {"*": 0.0}


def test_fixed_normalizer_clips_and_authors_variant():
    f = compute_feedback([0.2, 0.2], [11.0, -30.0], normalize=22.0)
    np.testing.assert_allclose(f, [0.5, -1.0], atol=1e-6)
    g = compute_feedback([0.2, 0.2, 0.2], [11.0, -30.0, 22.0], **AUTHORS_VARIANT)
    np.testing.assert_allclose(g, [0.5, -0.5, -0.5], atol=1e-6)
    np.testing.assert_allclose(compute_feedback([0.2], [-11.0], normalize="authors"), [-0.5])


def test_groups_normalize_separately():
    f = compute_feedback([0.5] * 4, [5.5, 11.0, 2.0, 8.0], groups=["a", "a", "b", "b"])
    np.testing.assert_allclose(f, [0.5, 0.0, 0.75, 0.0], atol=1e-6)
    assert f.normalizer_deg == {"a": 11.0, "b": 8.0}


@pytest.mark.parametrize(
    ("theta", "corr", "kw", "msg"),
    [
        ([0.1, np.nan], [0.0, 0.0], {}, "row 1: field 'theta'"),
        ([0.1, 0.2], [0.0, np.inf], {}, "row 1: field 'correction_deg'"),
        ([0.1, 1.5], [0.0, 0.0], {}, "row 1: theta=1.5 is outside"),
        ([0.1, 0.2], [0.0], {}, "theta has 2 rows but correction_deg has 1"),
        ([0.1], [0.0], {"normalize": "median"}, "normalize='median'"),
        ([0.1], [0.0], {"normalize": 0.0}, "must be > 0"),
        ([0.1], [0.0], {"groups": [1, 2]}, "one label per row"),
    ],
)
def test_errors_name_row_and_field(theta, corr, kw, msg):
    with pytest.raises(FeedbackError, match=msg.replace("(", r"\(").replace("[", r"\[")):
        compute_feedback(theta, corr, **kw)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(thetas, corrs), min_size=1, max_size=30), st.floats(0.0, 10.0))
def test_feedback_properties(rows, eps):
    theta = np.array([r[0] for r in rows])
    c = np.array([r[1] for r in rows])
    f = np.asarray(compute_feedback(theta, c, eps_deg=eps))
    assert np.all(f >= -1.0) and np.all(f <= 1.0)
    agree = (np.sign(c) == np.sign(theta)) | (np.abs(c) <= eps)
    assert np.all(f[agree] >= 0.0)
    assert np.all(f[~agree] <= 0.0)
    # a larger correction never gives better feedback, within each case
    m = np.abs(c).max()
    if m > 0:
        cn = np.abs(c) / m
        np.testing.assert_allclose(f[agree], 1.0 - cn[agree], atol=1e-6)
        np.testing.assert_allclose(f[~agree], -cn[~agree], atol=1e-6)
    # "max" equals the fixed normalizer it reports
    if m > 0:
        g = compute_feedback(theta, c, eps_deg=eps, normalize=m)
        np.testing.assert_allclose(f, g, atol=1e-6)
    # mirror symmetry: a left-right flip (theta, c) -> (-theta, -c) keeps f
    np.testing.assert_allclose(f, compute_feedback(-theta, -c, eps_deg=eps), atol=1e-6)


def test_shape_feedback_threshold_then_alpha():
    f = np.array([0.4, -0.3, 0.0, -1.0])
    np.testing.assert_allclose(shape_feedback(f, alpha=0.5), [0.4, -0.15, 0.0, -0.5])
    np.testing.assert_allclose(shape_feedback(f, threshold=True, alpha=0.5), [1, -0.5, 0, -0.5])
    np.testing.assert_allclose(shape_feedback(f, threshold=True, alpha=0.0), [1, 0, 0, 0])


def test_axis_to_degrees():
    np.testing.assert_allclose(axis_to_degrees([-1, 0.5]), [-22.0, 11.0])
    np.testing.assert_allclose(axis_to_degrees([0.5], range_deg=30), [15.0])
    with pytest.raises(FeedbackError, match="row 1: axis=1.2"):
        axis_to_degrees([0.0, 1.2])


def test_aggregate_and_disagreement():
    a = np.array([[10.0, 0.0, -8.0, np.nan], [6.0, 0.0, 8.0, 2.0]])
    np.testing.assert_allclose(aggregate_corrections(a), [8.0, 0.0, 0.0, 2.0])
    np.testing.assert_allclose(aggregate_corrections(a, "median"), [8.0, 0.0, 0.0, 2.0])
    r = disagreement(a, theta=[0.2, 0.1, -0.2, 0.0])
    assert r["n_frames"] == 3 and r["n_annotators"] == 2
    assert r["mean_abs_diff_deg"] == pytest.approx((4 + 0 + 16) / 3)
    # frame 2: one pushes left, the other right
    assert r["direction_agreement"] == pytest.approx(0.5)
    assert 0.0 <= r["feedback_sign_agreement"] <= 1.0
    assert np.isnan(r["per_frame_std_deg"][3])
    with pytest.raises(FeedbackError, match="annotators"):
        disagreement(a[:1])
