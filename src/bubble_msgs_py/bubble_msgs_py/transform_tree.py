"""The transform tree of /tf and /tf_static: the latest transform of each edge.

A bag recorded on a cell holds the arm's pose as edges of the tf tree (robot_state_publisher
and the drivers publish parent -> child transforms), not as one grasp pose, and so does a
live cell (the arm bridge's `pose_source` tf). This tree keeps
each child's latest transform from its parent and composes a chain between any two frames
that share a root, as tf2 would at the latest time. Replay is quasi-static (the arm settles
between actions), so the latest edge stands for the edge at the time of the images. No
rclpy here.
"""

from bubble_msgs_py.se3 import invert_transform
import numpy as np


class TransformTree:
    """Edges parent -> child, each the latest T_parent_child (4, 4) and its stamp (ns)."""

    def __init__(self):
        self.parents = {}  # child: (parent, T_parent_child, stamp ns)

    def add(self, parent, child, transform, stamp_ns):
        """Take one edge; a frame moved to another parent follows its newest edge."""
        self.parents[child.lstrip('/')] = (parent.lstrip('/'), np.asarray(transform), stamp_ns)

    def path_to_root(self, frame):
        """Return the frames from `frame` up to its root, both included (a loop: the walk)."""
        path = [frame.lstrip('/')]
        while path[-1] in self.parents and self.parents[path[-1]][0] not in path:
            path.append(self.parents[path[-1]][0])
        return path

    def _to_root(self, frame):
        """Return (root, T_root_frame (4, 4)); (None, None) on a loop of edges."""
        transform, seen = np.eye(4), {frame}
        while frame in self.parents:
            parent, edge, _ = self.parents[frame]
            transform = edge @ transform
            if parent in seen:  # a loop in the recorded edges: no tree to walk
                return None, None
            seen.add(parent)
            frame = parent
        return frame, transform

    def lookup(self, target, source):
        """Return T_target_source (4, 4), or None when the two frames are not connected.

        T_target_source maps points in `source` to `target`: with target 'base_link' and
        source 'tool0', the flange's pose in the base frame.
        """
        target_root, root_target = self._to_root(target.lstrip('/'))
        source_root, root_source = self._to_root(source.lstrip('/'))
        if target_root is None or target_root != source_root:
            return None
        return invert_transform(root_target) @ root_source
