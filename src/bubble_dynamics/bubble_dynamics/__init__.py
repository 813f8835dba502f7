"""Membrane dynamics.

Tactile encoder/decoder, PointNet object embedding, membrane dynamics and baseline models,
transition datasets from bags, training, the collector node.
"""
