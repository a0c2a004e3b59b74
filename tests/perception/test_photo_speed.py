"""What makes naming the target by its photo and perceiving a frame cheaper must not change an
answer: descriptors shared between photos of the same pixels, similarities worked out at one
pass, and the libraries' thread limits while perceiving."""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from shelfpick.perception.appearance import similarities, similarity
from shelfpick.perception.target_image import TargetImage
from shelfpick.perception.threads import limited_threads


def _photo(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (40, 30, 3), dtype=np.uint8)


def test_two_photos_of_the_same_pixels_share_their_descriptors(config):
    ac = config.perception.look
    first = TargetImage.of_array(_photo(1), "first").remembered(4)
    wants = first.histograms(ac)
    again = TargetImage.of_array(_photo(1), "again").remembered(4)
    assert again.histograms(ac) is wants  # worked out once, for the first
    assert again.name == "again"  # the name errors call it by is the caller's


def test_a_photo_of_other_pixels_gets_its_own_descriptors(config):
    ac = config.perception.look
    a = TargetImage.of_array(_photo(2)).remembered(4)
    b = TargetImage.of_array(_photo(3)).remembered(4)
    assert a.digest() != b.digest()
    assert a.histograms(ac) is not b.histograms(ac)
    alpha = np.dstack([_photo(2), np.full((40, 30), 255, np.uint8)])
    assert TargetImage.of_array(alpha).digest() != a.digest()  # the alpha is part of what it shows


def test_only_the_last_photos_are_kept(config):
    ac = config.perception.look
    old = TargetImage.of_array(_photo(4)).remembered(2)
    kept = old.histograms(ac)
    for seed in (5, 6):  # two more photos named: the first is forgotten
        TargetImage.of_array(_photo(seed)).remembered(2)
    assert TargetImage.of_array(_photo(4)).remembered(2).histograms(ac) is not kept


def test_keep_zero_shares_nothing(config):
    ac = config.perception.look
    a = TargetImage.of_array(_photo(7)).remembered(0)
    b = TargetImage.of_array(_photo(7)).remembered(0)
    assert a.histograms(ac) is not b.histograms(ac)
    assert all(np.array_equal(x, y) for x, y in zip(a.histograms(ac), b.histograms(ac)))


def test_shared_descriptors_are_those_worked_out_afresh(config):
    ac, fc = config.perception.look, config.perception.target.features
    rgb = np.zeros((120, 90, 3), np.uint8)
    cv2.putText(rgb, "ab", (5, 80), cv2.FONT_HERSHEY_SIMPLEX, 2.0, (250, 200, 40), 4)
    shared = TargetImage.of_array(rgb).remembered(4)
    shared.keypoints(fc)
    fresh = TargetImage.of_array(rgb)
    for x, y in zip(TargetImage.of_array(rgb).remembered(4).keypoints(fc), fresh.keypoints(fc)):
        assert np.array_equal(x.points, y.points) and len(x) == len(y) > 0
    assert all(np.array_equal(x, y) for x, y in zip(shared.histograms(ac), fresh.histograms(ac)))


histograms = arrays(np.float64, st.tuples(st.integers(1, 5), st.just(12)), elements=st.floats(0, 1))


@given(a=histograms, b=histograms)
def test_similarities_are_the_pairwise_similarities_exactly(a, b):
    got = similarities(a, b)
    assert got.shape == (len(a), len(b))
    assert all(got[i, j] == similarity(a[i], b[j]) for i in range(len(a)) for j in range(len(b)))


def test_perception_runs_with_the_thread_limit_and_gives_them_back():
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas() -> set[int]:
        return {int(i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"}

    was = cv2.getNumThreads()
    cv2.setNumThreads(3)
    try:
        with threadpool_limits(limits=2, user_api="blas"):  # as a two-core machine starts
            assert blas() == {2}
            with limited_threads(1):
                assert cv2.getNumThreads() == 1
                assert blas() == {1}
            assert cv2.getNumThreads() == 3
            assert blas() == {2}
            with limited_threads(0):  # no limit: as the libraries were
                assert cv2.getNumThreads() == 3
                assert blas() == {2}
    finally:
        cv2.setNumThreads(was)
