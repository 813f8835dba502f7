"""The drawing board: the marker's trace at 1 px/mm, AprilTags, and a top-down camera view.

The layout (size, tags, pixel <-> world) is bubble_msgs_py.board's, which the drawing
evaluation shares.
"""

from dataclasses import dataclass

from bubble_msgs_py.board import (board_shape, BOARD_SIZE_M, PX_PER_M, tag_corners_on_board,
                                  TAG_SIZE_M, world_to_board_px)
import cv2
import numpy as np

INK_RGB = (20, 40, 160)
TABLE_RGB = (90, 110, 120)
TRACE_WIDTH_M = 0.003


class DrawingBoard:
    """The board's RGB raster, to which the marker adds ink where it touches."""

    def __init__(self):
        self.shape = board_shape()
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
