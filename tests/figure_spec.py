"""What a matplotlib figure shows, read back before it is written: for tests of the report figures by value."""

from __future__ import annotations

import numpy as np


def line_spec(line) -> dict:
    return {"x": np.asarray(line.get_xdata(), dtype=float).tolist(), "y": np.asarray(line.get_ydata(), dtype=float).tolist(),
            "style": line.get_linestyle(), "color": line.get_color(), "lw": line.get_linewidth(),
            "alpha": line.get_alpha(), "label": line.get_label()}


def axes_spec(ax) -> dict:
    legend = ax.get_legend()
    return {"lines": [line_spec(line) for line in ax.get_lines()], "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
            "ylabel_size": ax.yaxis.label.get_fontsize(), "title": ax.get_title(), "yscale": ax.get_yscale(),
            "legend": None if legend is None else {"loc": legend._loc, "ncol": legend._ncols,
                                                   "fontsize": legend.get_texts()[0].get_fontsize() if legend.get_texts() else None,
                                                   "texts": [t.get_text() for t in legend.get_texts()]}}


def figure_spec(fig) -> dict:
    axes = fig.axes
    shared = all(axes[0].get_shared_x_axes().joined(axes[0], ax) for ax in axes[1:]) if len(axes) > 1 else None
    return {"size": tuple(float(v) for v in fig.get_size_inches()), "axes": [axes_spec(ax) for ax in axes],
            "sharex": shared}


def capture_figures(monkeypatch, module) -> dict:
    """Patch `module.save_figure` to record each figure's spec by file name (then write it as before)."""
    import matplotlib.pyplot as plt

    drawn = {}
    real = module.save_figure

    def save(plt_, path, fig):
        drawn[path.name] = figure_spec(fig)
        real(plt_, path, fig)
        drawn[path.name]["closed"] = not plt.fignum_exists(fig.number)

    monkeypatch.setattr(module, "save_figure", save)
    return drawn
