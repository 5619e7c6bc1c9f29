"""Adaptive slabs: graded meshes in 1D and 2D, their transfers, on either engine.

May import app.tensor and the floors below it.
"""
