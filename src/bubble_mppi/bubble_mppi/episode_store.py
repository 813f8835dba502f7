"""The controller's episode kept in a file: its goal and its width band's anchor.

The anchor is the episode's first measured grasp width (ControllerParams.width_band). A
restarted controller must keep it, or each restart may open the grip by up to the band's
upper part, and after a few restarts no imprint is left to estimate a pose from.
"""

import json
import os


class EpisodeError(ValueError):
    """The episode file cannot be read or written; the text names it and says why."""


class EpisodeStore:
    """The episode (goal angle rad, anchor m) in the JSON file `path`; '' keeps none.

    `width_range` (m, m): the widths an anchor may have, the action space's.
    """

    def __init__(self, path, width_range):
        self.path, self.width_range = path, width_range
        self.episode = None  # (goal angle, anchor) as last loaded or saved

    def load(self):
        """Read the saved episode into `episode` (None where there is no file); return it.

        Raises EpisodeError for a file that does not hold an episode of this action space,
        leaving `episode` None.
        """
        self.episode = None
        if not self.path or not os.path.exists(self.path):
            return None
        try:
            with open(self.path) as stream:
                saved = json.load(stream)
            goal, width = float(saved['goal_angle_rad']), float(saved['start_width_m'])
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise EpisodeError(f'{self.path}: {err}') from None
        low, high = self.width_range
        if not low <= width <= high:
            raise EpisodeError(f'{self.path}: width {width} m is outside the action space')
        self.episode = goal, width
        return self.episode

    def anchor(self, goal_angle):
        """Return the saved episode's width (m) if it was toward `goal_angle`, else None."""
        if self.episode is None or self.episode[0] != goal_angle:
            return None
        return self.episode[1]

    def save(self, goal_angle, width):
        """Keep the episode toward `goal_angle` (rad) anchored at `width` (m).

        Written whole or not at all (a temporary file replaced); raises EpisodeError if the
        file cannot be written, the episode then kept in memory only. Without a file,
        nothing is kept: a restart starts a new episode.
        """
        if not self.path:
            return
        self.episode = goal_angle, width
        temporary = f'{self.path}.tmp'
        try:
            with open(temporary, 'w') as stream:
                json.dump({'goal_angle_rad': goal_angle, 'start_width_m': width}, stream)
            os.replace(temporary, self.path)
        except OSError as err:
            raise EpisodeError(f'{self.path}: {err}') from None
