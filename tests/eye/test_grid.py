import numpy as np
import pytest

from service.eye.grid import Grid, Rect, cell_distance


def test_cell_edges_follow_floor_rule():
    g = Grid(100, 50, 21)
    assert list(g.x_edges[:4]) == [0, 4, 9, 14]  # floor(100*i/21)
    assert g.x_edges[-1] == 100 and g.y_edges[-1] == 50
    assert list(g.y_edges[:4]) == [0, 2, 4, 7]  # floor(50*i/21)


def test_pixel_cell_round_trip_on_every_cell():
    g = Grid(179, 192)
    for row in range(g.n):
        for col in range(g.n):
            cx, cy = g.cell_center(col, row)
            assert g.cell_of(cx, cy) == (col, row)
            r = g.cell_rect(col, row)
            assert g.cell_of(r.x, r.y) == (col, row)
            assert g.cell_of(r.x + r.w - 0.01, r.y + r.h - 0.01) == (col, row)


def test_pixels_outside_are_clipped_to_border_cells():
    g = Grid(210, 210)
    assert g.cell_of(-5, -5) == (0, 0)
    assert g.cell_of(1000, 1000) == (20, 20)


def test_count_boxes_by_centre_and_cap():
    g = Grid(210, 210)
    boxes = np.array([[0, 0, 10, 10]] * 12 + [[100, 100, 10, 10]])  # centres (5,5) and (105,105)
    counts = g.count_boxes(boxes, cap=9)
    assert counts[0, 0] == 9
    assert counts[10, 10] == 1
    assert counts.sum() == 10
    assert g.count_boxes(np.zeros((0, 4))).sum() == 0


def test_grid_rejects_images_smaller_than_grid():
    with pytest.raises(ValueError):
        Grid(20, 100)


def test_cell_distance_is_euclidean():
    assert cell_distance((0, 0), (1, 1)) == pytest.approx(np.sqrt(2))
    assert Rect(0, 0, 3, 4).area == 12
