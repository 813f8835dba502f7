"""MPPI control through the membrane dynamics.

Task costs, the controller node, offline replay of recorded bags and the protocols' scoring.
"""
