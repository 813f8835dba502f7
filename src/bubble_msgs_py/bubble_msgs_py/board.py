"""The drawing board's layout, shared by the simulated cell and the drawing evaluation.

The board (565 mm along world x by 860 mm along world y, appendix B.2's 565x860 image at
1 px/mm) lies on the table, its top at z = 0, centred at world (0, 0). Row r of its
raster covers world x = -282.5 + r mm, column c covers world y = -430 + c mm. Three
AprilTag 36h11 markers (ids 0, 1, 2) sit in three corners; the evaluation finds the board
in the top-down camera image by them.
"""

import numpy as np

BOARD_SIZE_M = (0.565, 0.86)   # along world x (rows), along world y (columns)
PX_PER_M = 1000
TAG_SIZE_M = 0.06
TAG_MARGIN_M = 0.015
TAG_IDS = (0, 1, 2)


def board_shape():
    """Return the raster's (rows, cols): (565, 860)."""
    return tuple(int(round(s * PX_PER_M)) for s in BOARD_SIZE_M)


def tag_corners_on_board():
    """Return {tag id: (4, 2) corners in board pixels (col, row)}, clockwise from top-left.

    Tags 0, 1, 2 are in the corners at (row 0, col 0), (row 0, last col), (last row, col 0).
    """
    rows, cols = board_shape()
    size = TAG_SIZE_M * PX_PER_M
    margin = TAG_MARGIN_M * PX_PER_M
    origins = {0: (margin, margin), 1: (cols - margin - size, margin),
               2: (margin, rows - margin - size)}
    square = np.array([[0, 0], [size, 0], [size, size], [0, size]])
    return {tag: square + np.array(origin) for tag, origin in origins.items()}


def world_to_board_px(x, y):
    """Return board (col, row) pixel coordinates of a world point (x, y) on the board, m."""
    return ((np.asarray(y) + BOARD_SIZE_M[1] / 2) * PX_PER_M,
            (np.asarray(x) + BOARD_SIZE_M[0] / 2) * PX_PER_M)
