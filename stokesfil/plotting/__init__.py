"""Figures: the beat of a run (:mod:`.beat`)."""

from .beat import beat_figure, warm_up

__all__ = ["beat_figure", "warm_up"]
