"""Reporting: plots, animation and tables of results, in SI units for people."""

from .animation import animate
from .plots import plot_result

__all__ = ["animate", "plot_result"]
