"""The episode's turn gain: how far the tool turns in hand against how far a model predicts.

A model can be biased on the turn of one tool while right on its direction: pushed into the
table, a pressed tool pivots further than the training data's mostly lifted tools did. Each
action gives one pair, the model's predicted turn (its predicted angle less the estimate it
started from) and the turn that followed (the next estimate less that one); the gain k is
their least-squares ratio, turn = k predicted turn, shrunk toward 1 by a prior of
`prior_deg` of predicted turn. The controller scales every predicted turn of the episode's
later actions by k (bubble_mppi.controller), so it is given to every method alike.
"""

import math

# the prior: one pseudo-action of this predicted turn with gain 1, so the first action's
# pair (about 10 degrees) moves k most of the way, and a noisy pair of 1 degree hardly
PRIOR_DEG = 5.0
# k stays within these: a tool that hardly turns (stuck, or lifted off) must not flip or
# freeze the predictions
GAIN_LIMITS = (0.5, 3.0)


class TurnGain:
    """The least-squares gain of observed over predicted turns (rad), shrunk toward 1."""

    def __init__(self, prior_deg=PRIOR_DEG, limits=GAIN_LIMITS):
        self.prior = math.radians(prior_deg) ** 2
        self.limits = limits
        self.reset()

    def reset(self):
        """Forget the episode's pairs: k is 1 again."""
        self.products, self.squares = self.prior, self.prior

    def update(self, predicted_turn, turn):
        """Add one action's pair (rad); non-finite ones are left out."""
        if math.isfinite(predicted_turn) and math.isfinite(turn):
            self.products += predicted_turn * turn
            self.squares += predicted_turn ** 2

    @property
    def gain(self):
        """k: the least-squares turn / predicted turn, within `limits`."""
        low, high = self.limits
        return min(max(self.products / self.squares, low), high)
