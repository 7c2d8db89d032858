"""The map figures: the bound width on its own scale, and contour labels inside the axes."""

from __future__ import annotations

import numpy as np
import pytest

import benchkit.maps.plots as plots


@pytest.fixture
def captured(monkeypatch):
    """The figures the plot functions make, kept open instead of written."""
    figs = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: figs.append(fig) or path)
    yield figs
    import matplotlib.pyplot as plt

    for f in figs:
        plt.close(f)


def test_bound_width_is_upper_minus_lower_on_its_own_colour_scale(mapset, captured):
    r = mapset.nearest_ratio_index(0.378)
    plots.plot_bound_width(mapset, r, "unused.png")
    plots.plot_torque_loss(mapset, r, "unused.png")
    width_fig, loss_fig = captured
    width = mapset.loss_upper_nm[:, r, :] - mapset.loss_lower_nm[:, r, :]
    cs = width_fig.axes[0].collections[0]  # the filled contours
    np.testing.assert_array_equal(cs.get_array().shape, cs.levels[:-1].shape)
    lo, hi = cs.levels[0], cs.levels[-1]
    step = cs.levels[1] - cs.levels[0]
    # the scale spans the width, to one level step each side (levels are rounded); EPS: float
    # rounding of upper - lower against a round level
    EPS = 1e-9
    assert lo - EPS <= np.nanmin(width) < lo + step and hi - step < np.nanmax(width) <= hi + EPS
    loss_levels = loss_fig.axes[0].collections[0].levels
    # on Figure 4's scale the whole width would fit into a fraction of the range: why it has its own
    assert np.nanmax(width) < 0.25 * (loss_levels[-1] - loss_levels[0])


def test_contour_labels_lie_inside_their_axes(mapset, captured):
    plots.plot_torque_loss(mapset, mapset.nearest_ratio_index(0.378), "unused.png")
    plots.plot_bound_width(mapset, mapset.nearest_ratio_index(0.378), "unused.png")
    plots.plot_efficiency_ratio_torque(mapset, 2, "unused.png")
    plots.plot_efficiency_speed_torque(mapset, mapset.nearest_ratio_index(0.7), "unused.png")
    n_labels = 0
    for fig in captured:
        renderer = fig.canvas.get_renderer()
        fig.canvas.draw()
        for ax in fig.axes:
            box = ax.get_window_extent(renderer)
            for t in ax.texts:  # clabel's labels
                n_labels += 1
                e = t.get_window_extent(renderer)
                assert box.x0 <= e.x0 and e.x1 <= box.x1 and box.y0 <= e.y0 and e.y1 <= box.y1, t.get_text()
    assert n_labels >= 8  # the figures have labels at all
