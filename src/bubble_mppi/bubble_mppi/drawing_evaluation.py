"""The paper's drawing evaluation (appendix B.2): find the board, unwarp, threshold, score.

From the top-down camera image of the board: detect the three AprilTags (OpenCV's aruco
AprilTag 36h11 dictionary), fit the homography from their 12 corners to where they sit on
the board (bubble_msgs_py.board), unwarp to the 565x860 board at 1 px/mm, and find the
drawing D_meas by Gaussian adaptive thresholding (dark on the white board; the tags are
masked out, and so is a thin frame at the board's edge, where the table shows). The score
is the paper's |D_meas AND D_goal| / |D_meas|; we also report the coverage, the fraction of
the goal line's length along which something was drawn within the tolerance (in a planar
cell the marker cannot leave the line sideways, so the score alone says little).
"""

from dataclasses import dataclass

from bubble_msgs_py.board import (board_shape, PX_PER_M, tag_corners_on_board, TAG_IDS,
                                  world_to_board_px)
import cv2
import numpy as np

GOAL_HALF_WIDTH_M = 0.004   # the goal line's tolerance either side, m (our choice)
TAG_CLEARANCE_PX = 8        # around each tag, left out of the drawing mask
EDGE_PX = 6                 # the board's edge, left out too
THRESHOLD_BLOCK_PX = 31     # adaptive threshold neighbourhood (odd), px
THRESHOLD_OFFSET = 25       # how much darker than its neighbourhood ink is (grey levels)


class DrawingEvaluationError(Exception):
    """The board cannot be found in the image: the text says why, in one line."""


@dataclass
class DrawingScore:
    """score = |meas & goal| / |meas|; coverage: drawn fraction of the line's length."""

    score: float
    coverage: float
    drawn_px: int
    goal_px: int


def board_homography(image):
    """Return the 3x3 homography from camera pixels to board pixels (col, row).

    Raises DrawingEvaluationError unless all three tags are found.
    """
    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
    detector = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11),
        cv2.aruco.DetectorParameters())
    corners, ids, _ = detector.detectMarkers(grey)
    ids = [] if ids is None else np.asarray(ids).reshape(-1)  # (K,) or (K, 1) by version
    found = {int(i): np.asarray(c).reshape(4, 2) for i, c in zip(ids, corners)}
    missing = sorted(set(TAG_IDS) - set(found))
    if missing:
        raise DrawingEvaluationError(
            f'board tags {missing} not found in the image (found {sorted(found)})')
    on_board = tag_corners_on_board()
    source = np.concatenate([found[t] for t in TAG_IDS]).astype(np.float32)
    target = np.concatenate([on_board[t] for t in TAG_IDS]).astype(np.float32)
    homography, _ = cv2.findHomography(source, target)
    if homography is None:
        raise DrawingEvaluationError('the board tags give no homography')
    return homography


def unwarp(image, homography):
    """Return the board (565, 860, ...) at 1 px/mm from a camera image."""
    rows, cols = board_shape()
    return cv2.warpPerspective(image, homography, (cols, rows), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)


def drawn_mask(board_image):
    """Return D_meas, the (565, 860) bool mask of the drawing on an unwarped board image."""
    grey = cv2.cvtColor(board_image, cv2.COLOR_RGB2GRAY) if board_image.ndim == 3 \
        else board_image
    ink = cv2.adaptiveThreshold(grey, 1, cv2.ADAPTIVE_THRESH_GAUSSIAN_C, cv2.THRESH_BINARY_INV,
                                THRESHOLD_BLOCK_PX, THRESHOLD_OFFSET).astype(bool)
    for corners in tag_corners_on_board().values():
        low = np.floor(corners.min(0)).astype(int) - TAG_CLEARANCE_PX
        high = np.ceil(corners.max(0)).astype(int) + TAG_CLEARANCE_PX
        ink[max(low[1], 0):high[1], max(low[0], 0):high[0]] = False
    ink[:EDGE_PX], ink[-EDGE_PX:], ink[:, :EDGE_PX], ink[:, -EDGE_PX:] = False, False, False, False
    return ink


def _line_px(start, end):
    """Return the board pixels (col, row) of world points start and end (x, y), m."""
    return [np.array(world_to_board_px(*p), dtype=float) for p in (start, end)]


def goal_mask(start, end, half_width=GOAL_HALF_WIDTH_M):
    """Return D_goal: the line between world points start and end (x, y), m, as a mask."""
    mask = np.zeros(board_shape(), np.uint8)
    a, b = (tuple(int(round(v)) for v in p) for p in _line_px(start, end))
    cv2.line(mask, a, b, 1, max(1, int(round(2 * half_width * PX_PER_M))), cv2.LINE_8)
    return mask.astype(bool)


def coverage(measured, start, end, half_width=GOAL_HALF_WIDTH_M):
    """Return the fraction of the line start -> end (world, m) with a drawing within tolerance."""
    a, b = _line_px(start, end)
    samples = max(2, int(np.ceil(np.linalg.norm(b - a))) + 1)  # one per pixel of length
    points = np.rint(a + np.linspace(0.0, 1.0, samples)[:, None] * (b - a)).astype(int)
    radius = max(1, int(round(half_width * PX_PER_M)))
    near = cv2.dilate(measured.astype(np.uint8), np.ones((2 * radius + 1,) * 2, np.uint8))
    rows, cols = board_shape()
    inside = (points[:, 0] >= 0) & (points[:, 0] < cols) & (points[:, 1] >= 0) & (
        points[:, 1] < rows)
    hits = near[points[inside, 1], points[inside, 0]].astype(bool)
    return float(hits.sum() / samples)


def drawing_score(measured, goal, start, end):
    """Return the `DrawingScore` of D_meas against D_goal (bool masks) for the line."""
    both = int(np.count_nonzero(measured & goal))
    drawn, wanted = int(np.count_nonzero(measured)), int(np.count_nonzero(goal))
    return DrawingScore(both / drawn if drawn else 0.0, coverage(measured, start, end),
                        drawn, wanted)


def evaluate_drawing(camera_image, start, end):
    """Return the `DrawingScore` of a top-down board image for the goal line start -> end."""
    board = unwarp(camera_image, board_homography(camera_image))
    return drawing_score(drawn_mask(board), goal_mask(start, end), start, end)
