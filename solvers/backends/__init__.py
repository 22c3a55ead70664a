"""Solver backends: one small module per library, all reading a ConvexProgram.

``clarabel`` (SOCP/QP, persistent per problem structure), ``highs`` (LP), and
``qpsolvers`` (QP, any installed qpsolvers solver, residuals checked). Which of them
(or the readable cvxpy programs of :mod:`solvers.reference`) solves which problem is
the one table of :mod:`solvers.dispatch`.
"""

from .clarabel_backend import solve_clarabel
from .highs_backend import solve_highs
from .qpsolvers_backend import solve_qpsolvers

__all__ = ["solve_clarabel", "solve_highs", "solve_qpsolvers"]
