"""Each rule of the epsilon-dominance archive on hand-built cases (eps = 1, origin 0, so boxes are floors)."""

from __future__ import annotations

import numpy as np
import pytest

from robur_opt.ga.archive import EpsilonArchive, Outcome


def archive_with(*points):
    archive = EpsilonArchive(np.array([1.0, 1.0]))
    for k, p in enumerate(points):
        archive.add(np.array([float(k)]), np.array(p, float))
    return archive


def members(archive):
    return sorted(tuple(f) for f in archive.F)


def test_candidate_in_a_box_dominated_by_a_member_box_is_rejected():
    archive = archive_with([1.5, 1.5])             # box (1, 1)
    assert archive.add(np.array([9.0]), np.array([2.9, 1.1])) is Outcome.REJECTED_BOX_DOMINATED   # box (2, 1)
    # even though (2.9, 1.1) is not Pareto-dominated by (1.5, 1.5): box dominance is what counts
    assert members(archive) == [(1.5, 1.5)]


def test_candidate_whose_box_dominates_member_boxes_removes_them():
    archive = archive_with([1.5, 3.5], [3.5, 1.5], [5.5, 0.5])   # boxes (1,3), (3,1), (5,0)
    outcome = archive.add(np.array([9.0]), np.array([0.9, 1.9]))   # box (0,1) dominates (1,3) and (3,1)
    assert outcome is Outcome.ADDED_DOMINATING_BOXES
    assert members(archive) == [(0.9, 1.9), (5.5, 0.5)]


def test_same_box_pareto_dominating_candidate_replaces_the_member():
    archive = archive_with([1.6, 1.7])
    assert archive.add(np.array([9.0]), np.array([1.5, 1.6])) is Outcome.REPLACED_SAME_BOX
    assert members(archive) == [(1.5, 1.6)]


def test_same_box_dominated_candidate_is_rejected():
    archive = archive_with([1.2, 1.2])
    assert archive.add(np.array([9.0]), np.array([1.3, 1.9])) is Outcome.REJECTED_SAME_BOX
    assert members(archive) == [(1.2, 1.2)]


def test_same_box_non_dominated_nearest_to_the_corner_wins():
    archive = archive_with([1.1, 1.8])              # distance to corner (1, 1): sqrt(0.01 + 0.64)
    assert archive.add(np.array([9.0]), np.array([1.5, 1.4])) is Outcome.REPLACED_SAME_BOX   # sqrt(0.25 + 0.16)
    assert archive.add(np.array([8.0]), np.array([1.05, 1.9])) is Outcome.REJECTED_SAME_BOX  # farther again
    assert members(archive) == [(1.5, 1.4)]


def test_candidate_in_a_new_non_dominated_box_is_added():
    archive = archive_with([1.5, 3.5])
    assert archive.add(np.array([9.0]), np.array([3.5, 1.5])) is Outcome.ADDED
    assert len(archive) == 2


def test_at_most_one_member_per_box_and_boxes_mutually_non_dominated():
    rng = np.random.default_rng(0)
    archive = EpsilonArchive(np.array([0.1, 0.1]))
    for _ in range(3000):
        f1 = rng.uniform()
        archive.add(np.array([f1]), np.array([f1, 1.0 - np.sqrt(f1) + 0.3 * rng.uniform()]))
    boxes = np.array([archive.box(f) for f in archive.F])
    assert len({tuple(b) for b in boxes}) == len(boxes)
    for i in range(len(boxes)):
        for j in range(len(boxes)):
            if i != j:
                assert not (np.all(boxes[i] <= boxes[j]) and np.any(boxes[i] < boxes[j]))


@pytest.mark.parametrize("epsilon", [[0.0, 1.0], [1.0, -1.0], [np.inf, 1.0]])
def test_bad_epsilon_rejected(epsilon):
    with pytest.raises(ValueError, match="epsilon"):
        EpsilonArchive(np.array(epsilon))
