"""The drawing board: the marker's trace at 1 px/mm, AprilTags, and a top-down camera view.

The board (0.56 m along world x by 0.86 m along world y) lies on the table, its top at
z = 0, centred at world (0, 0). Its raster has one pixel per millimetre: row r covers
world x = -0.28 + r mm, column c covers world y = -0.43 + c mm. Three AprilTag 36h11
markers (ids 0, 1, 2) sit in three corners, so that the paper's evaluation (appendix B.2:
detect the tags, unwarp, threshold) can find the board in the camera image.
"""

from dataclasses import dataclass

import cv2
import numpy as np

BOARD_SIZE_M = (0.56, 0.86)   # along world x (rows), along world y (columns)
PX_PER_M = 1000
TAG_SIZE_M = 0.06
TAG_MARGIN_M = 0.015
TAG_IDS = (0, 1, 2)
INK_RGB = (20, 40, 160)
TABLE_RGB = (90, 110, 120)
TRACE_WIDTH_M = 0.003


def tag_corners_on_board():
    """Return {tag id: (4, 2) corners in board pixels (col, row)}, clockwise from top-left.

    Tags 0, 1, 2 are in the corners at (row 0, col 0), (row 0, last col), (last row, col 0).
    """
    rows, cols = (int(round(s * PX_PER_M)) for s in BOARD_SIZE_M)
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


class DrawingBoard:
    """The board's RGB raster, to which the marker adds ink where it touches."""

    def __init__(self):
        rows, cols = (int(round(s * PX_PER_M)) for s in BOARD_SIZE_M)
        self.shape = (rows, cols)
        self.clear()

    def clear(self):
        """Wipe the ink; keep the tags."""
        self.image = np.full(self.shape + (3,), 255, np.uint8)
        dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
        size = int(round(TAG_SIZE_M * PX_PER_M))
        for tag, corners in tag_corners_on_board().items():
            col, row = corners[0].astype(int)
            marker = cv2.aruco.generateImageMarker(dictionary, tag, size)
            self.image[row:row + size, col:col + size] = marker[..., None]
        self._last = None

    @property
    def ink(self):
        """Return the (rows, cols) bool mask of inked pixels."""
        return np.all(self.image == np.array(INK_RGB, np.uint8), axis=-1)

    def touch(self, x, y):
        """Ink the board along the marker's path to world point (x, y), m."""
        point = world_to_board_px(x, y)
        if self._last is not None:
            width = max(1, int(round(TRACE_WIDTH_M * PX_PER_M)))
            cv2.line(self.image, tuple(int(round(c)) for c in self._last),
                     tuple(int(round(c)) for c in point), INK_RGB, width, cv2.LINE_8)
        self._last = point

    def lift(self):
        """End the current stroke: the next touch starts a new one."""
        self._last = None


@dataclass(frozen=True)
class BoardCamera:
    """A pinhole camera above the board, looking down with a slight tilt (perspective)."""

    width: int = 640
    height: int = 480
    focal_px: float = 520.0
    position: tuple = (-0.06, 0.0, 1.0)    # world, m
    tilt_rad: float = 0.08                 # rotation about world y, away from straight down

    def homography(self):
        """Return the 3x3 homography from board pixels (col, row) to camera pixels."""
        k = np.array([[self.focal_px, 0, self.width / 2], [0, self.focal_px, self.height / 2],
                      [0, 0, 1]])
        # Camera looking down: optical z = world -z, optical x = world y, optical y = world x.
        c, s = np.cos(self.tilt_rad), np.sin(self.tilt_rad)
        down = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        tilt = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
        world_to_camera = tilt @ down
        t = -world_to_camera @ np.asarray(self.position)
        board_to_world = np.array([[0.0, 1.0 / PX_PER_M, -BOARD_SIZE_M[0] / 2],
                                   [1.0 / PX_PER_M, 0.0, -BOARD_SIZE_M[1] / 2],
                                   [0.0, 0.0, 0.0]])  # (col, row, 1) -> world (x, y, 0)
        plane = np.column_stack([world_to_camera[:, 0], world_to_camera[:, 1], t])
        h = k @ plane @ np.vstack([board_to_world[:2], [0.0, 0.0, 1.0]])
        return h / h[2, 2]

    def render(self, board_image, rng=None, noise=2.0):
        """Return the camera's RGB image (height, width, 3) uint8 of the board on a table."""
        warped = cv2.warpPerspective(board_image, self.homography(), (self.width, self.height),
                                     flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                                     borderValue=TABLE_RGB)
        if rng is None:
            return warped
        grain = rng.standard_normal(warped.shape, dtype=np.float32) * noise
        return np.clip(warped + grain, 0, 255).astype(np.uint8)
