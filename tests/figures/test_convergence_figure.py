"""The energy-convergence figure: what it draws and how it writes."""

import numpy as np
import pytest
from matplotlib.figure import Figure
from matplotlib.image import imread

from reconfig.errors import ReconfigError
from reconfig.figures.convergence import draw_convergence, save_convergence_figure


def traces_and_baselines(seed=0, chains=5, iterations=50):
    rng = np.random.default_rng(seed)
    traces = np.minimum.accumulate(rng.uniform(0.1, 10, (chains, iterations)), axis=1)
    return traces, rng.uniform(0.5, 20, 200), np.minimum.accumulate(rng.uniform(1, 9, iterations))


def test_draws_best_chain_and_running_best_of_random_selection():
    traces, random_energies, greedy = traces_and_baselines()
    ax = Figure().add_subplot(1, 1, 1)
    draw_convergence(ax, traces, random_energies, greedy)
    lines = {line.get_label(): line for line in ax.get_lines()}
    best = next(v for k, v in lines.items() if k.startswith("best chain"))
    np.testing.assert_allclose(best.get_ydata(), traces[np.argmin(traces.min(axis=1))])
    rand = next(v for k, v in lines.items() if k.startswith("random selection"))
    np.testing.assert_allclose(rand.get_ydata(), np.minimum.accumulate(random_energies))
    # Equal evaluations: the last random draw sits where every chain has run its course.
    assert rand.get_xdata()[-1] == pytest.approx(200 / 5)
    assert ax.get_yscale() == "log"
    assert any(k.startswith("greedy") for k in lines)


def test_writes_png_atomically(tmp_path):
    traces, random_energies, greedy = traces_and_baselines()
    path = save_convergence_figure(tmp_path / "energy.png", traces, random_energies, greedy)
    image = imread(path)
    assert image.ndim == 3 and len(np.unique(image.reshape(-1, image.shape[2]), axis=0)) > 10
    assert [p.name for p in tmp_path.iterdir()] == ["energy.png"]


def test_bad_trace_shape_is_a_clear_error():
    with pytest.raises(ReconfigError, match="chains, iterations"):
        draw_convergence(Figure().add_subplot(1, 1, 1), np.ones(5))
