"""Soft Bubble perception.

Depth to deformation maps and tactile signature, imprint extraction, batched ICP tool pose,
contact projection, sensor evaluation.
"""
