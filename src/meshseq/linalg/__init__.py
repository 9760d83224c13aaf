"""Sparse linear algebra shared by every solver: factor once, solve many."""

from .cholesky import CholeskyFactor, available_backends, default_backend, factor_spd

__all__ = ["CholeskyFactor", "factor_spd", "available_backends", "default_backend"]
