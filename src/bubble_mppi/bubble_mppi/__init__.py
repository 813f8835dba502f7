"""MPPI control through the membrane dynamics.

Task costs, action spaces, the controller node, offline replay and closed-loop evaluation.
"""
