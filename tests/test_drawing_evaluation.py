"""The drawing evaluation of appendix B.2 on the simulated board camera's images."""

from bubble_mppi.drawing_evaluation import (board_homography, DrawingEvaluationError,
                                            drawn_mask, evaluate_drawing, goal_mask, unwarp)
from bubble_msgs_py.board import board_shape, world_to_board_px
from bubble_sim.board import BoardCamera, DrawingBoard
import numpy as np
import pytest

START, END = (0.0, -0.15), (0.0, 0.05)


def camera_image(strokes, seed=0):
    """Render the board with ink along each stroke [(x, y), ...] (world, m)."""
    board = DrawingBoard()
    for stroke in strokes:
        for x, y in stroke:
            board.touch(x, y)
        board.lift()
    return BoardCamera().render(board.image, np.random.default_rng(seed)), board


def line(a, b, n=40):
    return [tuple(p) for p in np.linspace(a, b, n)]


def test_the_board_is_found_and_unwarped_at_one_pixel_per_millimetre():
    image, board = camera_image([line(START, END)])
    unwarped = unwarp(image, board_homography(image))
    assert unwarped.shape[:2] == board_shape() == (565, 860)
    measured = drawn_mask(unwarped)
    truth = board.ink
    # the unwarped drawing lies where the ink is, within the camera's resolution (~2 mm)
    near = np.zeros_like(truth)
    rows, cols = np.nonzero(truth)
    for dr in range(-3, 4):
        for dc in range(-3, 4):
            near[np.clip(rows + dr, 0, 564), np.clip(cols + dc, 0, 859)] = True
    assert measured.sum() > 100 and (measured & ~near).sum() < 0.02 * measured.sum()
    col, row = world_to_board_px(*START)
    assert measured[int(row) - 4:int(row) + 5, int(col) + 5:int(col) + 30].any()


def test_a_line_on_the_goal_scores_high_and_one_beside_it_low():
    on_goal = evaluate_drawing(camera_image([line(START, END)])[0], START, END)
    assert on_goal.score > 0.9 and on_goal.coverage > 0.8
    half = evaluate_drawing(camera_image([line(START, (0.0, -0.05))])[0], START, END)
    assert half.score > 0.9 and 0.35 < half.coverage < 0.65
    beside = evaluate_drawing(camera_image([line((0.03, -0.15), (0.03, 0.05))])[0], START,
                              END)
    assert beside.score < 0.05
    nothing = evaluate_drawing(camera_image([])[0], START, END)
    assert nothing.drawn_px < 20 and nothing.score <= 0.05


def test_the_goal_is_a_line_of_the_tolerance_width():
    goal = goal_mask(START, END)
    assert 7 <= goal.sum(0).max() <= 9 and 200 <= goal.sum(1).max() <= 210  # 200 mm + caps


def test_a_board_without_its_tags_is_a_clear_error():
    image, _ = camera_image([line(START, END)])
    image[:, :200] = 120  # hide the tags on one side
    with pytest.raises(DrawingEvaluationError, match=r'board tags \[.*\] not found'):
        board_homography(image)
