"""Controllers: Raibert's classic hopper (baseline) and, block by block, the paper's."""

from .raibert import raibert_hopper

__all__ = ["raibert_hopper"]
