"""Figures: the beat of a run (:mod:`.beat`)."""

import io

import matplotlib.pyplot as plt

from .beat import beat_figure

__all__ = ["beat_figure", "warm_up"]


def warm_up() -> None:
    """Draw a tiny figure (a line, a legend, titles) to a buffer and discard it.

    The first figure a process draws also loads the font and fills matplotlib's caches of
    text layout: about 0.1 s of the pair figure's 0.4 s on a Zen 5. ``stokesfil run`` calls
    this while its compiled loop runs (on the other core), so the figure processes it forks
    afterwards start warm."""
    fig = plt.figure(figsize=(2.0, 2.0))
    ax = fig.add_subplot()
    ax.plot([0.0, 1.0], [0.0, 1.0], label="a")
    ax.set_title("t", fontsize=9)
    ax.set_xlabel("x")
    ax.legend(fontsize=7)
    fig.suptitle("s", fontsize=10)
    fig.savefig(io.BytesIO(), format="png", dpi=30)
    plt.close(fig)
