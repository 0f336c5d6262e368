"""How every figure of the reports is finished and written (matplotlib, Agg).

Two things cost most of a report's drawing time, measured on ``irst up``'s figures
(``./irst bench report``): ``tight_layout``, which lays the figure out by drawing it once
more (the line-of-sight figure takes 0.59 of its time when laid out by hand), and the
minor ticks of a log axis, eight per decade, each a tick object with its lines (a Bode
figure over five decades takes 0.66 of its time with two per decade). So the figures
drawn on every run lay themselves out with fixed margins, and every log axis over three
decades or more keeps its minor ticks at 2 and 5 only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

LOG_MINOR_SUBS = (2.0, 5.0)
"""Minor ticks of a log axis: at 2 and 5 times each power of ten."""


def use_agg() -> Any:
    """Select the file-only backend and return ``matplotlib.pyplot``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


THIN_FROM_DECADES = 3.0
"""A log axis spanning at least this many decades gets :data:`LOG_MINOR_SUBS`; a
narrower one keeps matplotlib's minor ticks (over less than a decade they are the
labelled ticks: 2, 3, 4 x 10^k)."""


def thin_log_ticks(fig: Any) -> None:
    """Give every log axis of ``fig`` that spans :data:`THIN_FROM_DECADES` or more
    minor ticks at :data:`LOG_MINOR_SUBS` only (call it once the data are drawn)."""
    import math

    from matplotlib.ticker import LogLocator
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() != 'log':
                continue
            lo, hi = sorted(axis.get_view_interval())
            if lo > 0.0 and math.log10(hi / lo) >= THIN_FROM_DECADES:
                axis.set_minor_locator(LogLocator(subs=LOG_MINOR_SUBS))


def save(fig: Any, path: Path, *, title: str | None = None, title_size: float = 10,
         margins: dict[str, float] | None = None, dpi: int = 80) -> Path:
    """Title, lay out, write and close ``fig``; return ``path``.

    ``margins``: ``Figure.subplots_adjust``'s keywords (left, right, bottom, top, wspace,
    hspace; fractions of the figure) for a figure whose labels are known, else
    ``tight_layout`` (a second drawing) finds them. A figure made with a layout engine
    of its own (``constrained_layout``) keeps it.
    """
    plt = use_agg()
    thin_log_ticks(fig)
    if title is not None:
        fig.suptitle(title, fontsize=title_size)
    if margins is not None:
        fig.subplots_adjust(**margins)
    elif fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


__all__ = ['LOG_MINOR_SUBS', 'THIN_FROM_DECADES', 'save', 'thin_log_ticks', 'use_agg']
