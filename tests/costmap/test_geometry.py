import numpy as np

from costmap.geometry import (
    convex_region,
    densify,
    inside_convex,
    path_enters_region,
    polyline_nearest,
    region_distance,
    segments_cross,
)


def test_polyline_nearest_distance_and_arc_length():
    line = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]])
    d, s = polyline_nearest(np.array([[1.0, 1.0], [3.0, 2.0], [-1.0, 0.0]]), line)
    np.testing.assert_allclose(d, [1.0, 1.0, 1.0])
    np.testing.assert_allclose(s, [1.0, 4.0, 0.0])


def test_hull_inside_and_distance():
    square = convex_region(np.array([[0, 0], [2, 0], [2, 2], [0, 2], [1, 1]], dtype=float))
    assert len(square) == 4
    inside = inside_convex(np.array([[1.0, 1.0], [3.0, 1.0], [2.0, 1.0]]), square)
    assert inside.tolist() == [True, False, False]  # on the boundary is not inside
    np.testing.assert_allclose(region_distance(np.array([[1.0, 1.0], [3.0, 1.0]]), square), [0, 1])


def test_two_people_region_is_a_segment():
    seg = convex_region(np.array([[0.0, 0.0], [1.0, 0.0]]))
    assert len(seg) == 2
    assert not inside_convex(np.array([[0.5, 0.0]]), seg).any()
    np.testing.assert_allclose(region_distance(np.array([[0.5, 0.3]]), seg), [0.3])


def test_segments_cross():
    got = segments_cross(
        np.array([[0.0, -1.0], [0.0, 1.0], [3.0, -1.0]]),
        np.array([[0.0, 1.0], [0.0, 2.0], [3.0, 1.0]]),
        np.array([-1.0, 0.0]),
        np.array([1.0, 0.0]),
    )
    assert got.tolist() == [True, False, False]


def test_densify_spacing_and_crossing():
    pts = densify(np.array([[0.0, 0.0], [1.0, 0.0]]), 0.3)
    assert len(pts) == 5 and np.allclose(pts[-1], [1, 0])
    assert np.diff(pts[:, 0]).max() <= 0.3
    tri = convex_region(np.array([[0.4, -1.0], [0.6, -1.0], [0.5, 1.0]]))
    assert path_enters_region(pts, tri)
    assert not path_enters_region(pts + np.array([0.0, 5.0]), tri)
