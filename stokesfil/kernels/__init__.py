"""Regularized Stokeslet kernels (numba): free space and the wall image system."""

from .blakelet import regularized_blakelet, regularized_stokeslet
from .mobility import mobility_matrix, planar_mobility_matrix, planar_mobility_product

__all__ = [
    "regularized_blakelet",
    "regularized_stokeslet",
    "mobility_matrix",
    "planar_mobility_matrix",
    "planar_mobility_product",
]
