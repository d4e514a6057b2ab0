"""Inverse kinematics shaped like the arm's chain: one entry, ``Solver.solve`` (see solver)."""

from kinematics.ik.solver import IKResult, Solver

__all__ = ["IKResult", "Solver"]
