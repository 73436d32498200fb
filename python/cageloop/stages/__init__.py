"""Stages 3-9 on the grid: the grasping space, base points, caging loops and their stability, verification."""
