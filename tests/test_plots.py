"""Figures that cannot mislead: Figs. 2 and 4's bands stay inside the runs' range, the lines
are what their labels say, the ci band is reproducible, and a feature keeps its colour."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgb
from matplotlib.lines import Line2D

from bayes_featsel import plots
from bayes_featsel.domains.factory import FEATURES

PRIORS = ["uniform", "phi1", "phi2", "phi3", "phi4"]
LEARNERS = ["uniform", "full", "adaptive"]
PHASES = ["start", "end"]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def _heavy_tailed(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Returns like the factory's: -exp(normal)·1000, a long negative tail, a few near 0."""
    x = -np.exp(rng.normal(0.0, 1.5, shape)) * 1000.0
    near_zero = rng.random(shape) < 0.05
    return np.where(near_zero, rng.uniform(-5.0, 5.0, shape), x)


@pytest.fixture
def fig2_ds() -> xr.Dataset:
    rng = np.random.default_rng(11)
    runs, episodes = 6, 12
    returns = _heavy_tailed(rng, (len(PRIORS), runs, episodes))
    return xr.Dataset(
        {"returns": (("prior", "run", "episode"), returns)},
        coords={"prior": PRIORS, "run": np.arange(runs), "episode": np.arange(1, episodes + 1)},
        attrs={"training_policies": 5},
    )


@pytest.fixture
def fig4_ds() -> xr.Dataset:
    rng = np.random.default_rng(12)
    runs, tasks = 7, 5
    returns = _heavy_tailed(rng, (len(LEARNERS), runs, tasks, len(PHASES)))
    return xr.Dataset(
        {"returns": (("learner", "run", "task", "phase"), returns)},
        coords={
            "learner": LEARNERS,
            "run": np.arange(runs),
            "task": np.arange(1, tasks + 1),
            "phase": PHASES,
        },
    )


def _artists(ax, kind: str) -> dict[str, object]:
    """The lines (``kind="center"``) or band polygons (``"band"``) by their series key."""
    found = list(ax.get_lines()) if kind == "center" else list(ax.collections)
    out = {}
    for artist in found:
        gid = artist.get_gid() or ""
        if gid.startswith(f"{kind}:"):
            out[gid.removeprefix(f"{kind}:")] = artist
    return out


def _series(ds: xr.Dataset, figure: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Series key → (x, runs × x values) as the figure plots them."""
    if figure == "fig2":
        x = ds["episode"].values
        return {p: (x, ds["returns"].sel(prior=p).transpose("run", "episode").values)
                for p in PRIORS}  # fmt: skip
    x = ds["task"].values
    return {
        f"{m}:{ph}": (x, ds["returns"].sel(learner=m, phase=ph).transpose("run", "task").values)
        for m in LEARNERS
        for ph in PHASES
    }


def _plot(figure: str, ds: xr.Dataset, **kwargs):
    return getattr(plots, f"plot_{figure}")(ds, **kwargs)


def _band_edges(poly: PolyCollection, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest vertex of the band polygon at each x."""
    lo = np.full(x.shape, np.inf)
    hi = np.full(x.shape, -np.inf)
    for path in poly.get_paths():
        for vx, vy in path.vertices:
            k = np.flatnonzero(np.isclose(x, vx))
            assert k.size == 1, f"band vertex at x={vx} is not a plotted point"
            lo[k] = np.minimum(lo[k], vy)
            hi[k] = np.maximum(hi[k], vy)
    return lo, hi


@pytest.fixture(params=["fig2", "fig4"])
def figure(request, fig2_ds, fig4_ds):
    return request.param, fig2_ds if request.param == "fig2" else fig4_ds


@pytest.mark.parametrize("band", plots.BANDS)
def test_bands_stay_within_the_runs_range(figure, band):
    name, ds = figure
    ax = _plot(name, ds, band=band)
    polys = _artists(ax, "band")
    series = _series(ds, name)
    assert set(polys) == set(series)
    for key, (x, runs) in series.items():
        lo, hi = _band_edges(polys[key], x)
        assert np.all(lo >= runs.min(axis=0)), f"{band} band of {key} below every run"
        assert np.all(hi <= runs.max(axis=0)), f"{band} band of {key} above every run"


def test_unclipped_sd_band_would_leave_the_range(figure):
    # the data are such that the clipping matters: mean + sd is above the best run somewhere
    name, ds = figure
    for _, runs in _series(ds, name).values():
        if np.any(runs.mean(0) + runs.std(0, ddof=1) > runs.max(0)):
            return
    pytest.fail("test data too tame: the sd band never needs clipping")


@pytest.mark.parametrize(
    ("band", "center"),
    [("ci", np.mean), ("quantile", np.median), ("sd", np.mean)],
)
def test_line_is_the_documented_centre(figure, band, center):
    name, ds = figure
    ax = _plot(name, ds, band=band)
    lines = _artists(ax, "center")
    for key, (x, runs) in _series(ds, name).items():
        np.testing.assert_array_equal(lines[key].get_xdata(), x)
        np.testing.assert_allclose(lines[key].get_ydata(), center(runs, axis=0), rtol=1e-12)


def test_ci_band_is_reproducible_and_contains_the_mean(figure):
    name, ds = figure
    first = _artists(_plot(name, ds, band="ci", seed=3), "band")
    again = _artists(_plot(name, ds, band="ci", seed=3), "band")
    other = _artists(_plot(name, ds, band="ci", seed=4), "band")
    changed = False
    for key, (x, runs) in _series(ds, name).items():
        lo, hi = _band_edges(first[key], x)
        np.testing.assert_array_equal(_band_edges(again[key], x), (lo, hi))
        changed |= not np.array_equal(_band_edges(other[key], x), (lo, hi))
        mean = runs.mean(axis=0)
        assert np.all(lo <= mean * (1 + 1e-12) + 1e-9)
        assert np.all(mean <= hi * (1 - 1e-12) + 1e-9)
    assert changed, "another seed gave the very same bootstrap band"


def test_ci_band_matches_a_plain_bootstrap():
    rng = np.random.default_rng(0)
    runs = _heavy_tailed(rng, (8, 4))  # run × x
    da = xr.DataArray(runs, dims=("run", "x"))
    got = plots.band_interval(da, "ci", seed=5, n_boot=500)
    boot = np.random.default_rng(5)
    idx = boot.integers(0, 8, size=(500, 8))
    means = runs[idx].mean(axis=1)  # (n_boot, x)
    lo, hi = np.percentile(means, [2.5, 97.5], axis=0)
    np.testing.assert_allclose(got["lower"].values, np.maximum(lo, runs.min(0)), rtol=1e-10)
    np.testing.assert_allclose(got["upper"].values, np.minimum(hi, runs.max(0)), rtol=1e-10)
    assert set(got["center"].dims) == {"x"}


def test_quantile_band_is_the_10_and_90_percent_quantiles(figure):
    name, ds = figure
    polys = _artists(_plot(name, ds, band="quantile"), "band")
    for key, (x, runs) in _series(ds, name).items():
        lo, hi = _band_edges(polys[key], x)
        np.testing.assert_allclose(lo, np.quantile(runs, 0.1, axis=0), rtol=1e-12)
        np.testing.assert_allclose(hi, np.quantile(runs, 0.9, axis=0), rtol=1e-12)


def test_sd_band_is_mean_plus_minus_sd_where_inside(figure):
    name, ds = figure
    polys = _artists(_plot(name, ds, band="sd"), "band")
    for key, (x, runs) in _series(ds, name).items():
        lo, hi = _band_edges(polys[key], x)
        m, s = runs.mean(0), runs.std(0, ddof=1)
        np.testing.assert_allclose(lo, np.clip(m - s, runs.min(0), runs.max(0)), rtol=1e-12)
        np.testing.assert_allclose(hi, np.clip(m + s, runs.min(0), runs.max(0)), rtol=1e-12)


@pytest.mark.parametrize(
    ("band", "words"),
    [("ci", "95 % CI of the mean"), ("quantile", "10–90 % quantile"), ("sd", "clipped")],
)
def test_axis_label_says_which_band(figure, band, words):
    name, ds = figure
    label = _plot(name, ds, band=band).get_ylabel()
    assert words in label
    assert f"over {ds.sizes['run']} runs" in label or f"of {ds.sizes['run']} runs" in label


def test_default_band_is_ci(figure):
    name, ds = figure
    assert "95 % CI of the mean" in _plot(name, ds).get_ylabel()


@pytest.mark.parametrize("bad", ["std", "CI", None, 95])
def test_bad_band_raises_naming_it(figure, bad):
    name, ds = figure
    with pytest.raises(ValueError, match=r"band must be one of \['ci', 'quantile', 'sd'\]"):
        _plot(name, ds, band=bad)
    with pytest.raises(ValueError, match="band"):
        plots.band_description(bad)


def test_band_description_is_one_sentence_per_band():
    texts = {band: plots.band_description(band) for band in plots.BANDS}
    assert plots.BANDS == ("ci", "quantile", "sd")
    assert len(set(texts.values())) == 3
    assert "95 % bootstrap interval of the mean" in texts["ci"]
    assert "median" in texts["quantile"] and "90 %" in texts["quantile"]
    assert "standard deviation" in texts["sd"] and "clipped" in texts["sd"]
    assert all(t.count(". ") == 0 and not t.endswith(".") for t in texts.values())


@pytest.mark.parametrize("name, x", [("plot_fig2", "episode"), ("plot_fig4", "task")])
def test_band_figures_document_band_seed_and_n_boot(name, x):
    from numpydoc.docscrape import FunctionDoc

    doc = FunctionDoc(getattr(plots, name))
    params = {p.name: " ".join(p.desc) for p in doc["Parameters"]}
    assert {"band", "seed", "n_boot"} <= set(params)
    assert f"clipped to the runs' range at each {x}." in params["band"]
    assert [r.type for r in doc["Returns"]] == ["matplotlib.axes.Axes"]


def test_given_axes_are_returned(fig2_ds, fig4_ds):
    _, ax = plt.subplots(layout="constrained")
    assert plots.plot_fig2(fig2_ds, ax) is ax
    _, ax = plt.subplots(layout="constrained")
    assert plots.plot_fig4(fig4_ds, ax, band="sd") is ax


def test_fig4_task_ticks_are_integers(fig4_ds):
    ax = plots.plot_fig4(fig4_ds)
    ax.figure.canvas.draw()
    ticks = ax.get_xticks()
    assert ticks.size >= 2
    np.testing.assert_array_equal(ticks, np.round(ticks))


def test_fig4_legend_lies_outside_the_data_area(fig4_ds):
    ax = plots.plot_fig4(fig4_ds)
    fig = ax.figure
    fig.canvas.draw()
    box = ax.get_legend().get_window_extent().transformed(ax.transAxes.inverted())
    assert box.x0 >= 1 or box.y1 <= 0 or box.x1 <= 0 or box.y0 >= 1, box
    # and it is inside the figure (the saved image does not cut it off)
    fig_box = ax.get_legend().get_window_extent().transformed(fig.transFigure.inverted())
    assert fig_box.x0 >= 0 and fig_box.x1 <= 1 and fig_box.y0 >= 0 and fig_box.y1 <= 1


def test_band_interval_checks_its_arguments():
    da = xr.DataArray(np.zeros((3, 2)), dims=("run", "x"))
    with pytest.raises(ValueError, match="dim 'chain'"):
        plots.band_interval(da, dim="chain")
    with pytest.raises(ValueError, match="n_boot"):
        plots.band_interval(da, n_boot=0)


def test_a_single_run_gives_a_zero_width_band():
    da = xr.DataArray(np.array([[-5.0, -7.0]]), dims=("run", "x"))
    for band in plots.BANDS:
        out = plots.band_interval(da, band)
        for var in ("center", "lower", "upper"):
            np.testing.assert_array_equal(out[var].values, [-5.0, -7.0])


# --- one colour per feature -------------------------------------------------------------


def test_feature_palette_fixes_the_factory_features():
    full = plots.feature_palette()
    assert list(full) == list(FEATURES)
    assert len({tuple(c) for c in full.values()}) == 10
    part = plots.feature_palette(["Items", "PosMM", "PosUM"])
    assert all(part[f] == full[f] for f in part)
    assert list(part) == ["Items", "PosMM", "PosUM"]


def test_feature_palette_colours_other_features_deterministically():
    mixed = ["north", "PosUL", "east", "Items"]
    a = plots.feature_palette(mixed)
    assert a == plots.feature_palette(mixed)
    assert len({tuple(c) for c in a.values()}) == len(mixed)
    assert a["PosUL"] == plots.feature_palette()["PosUL"]
    many = [f"f{i}" for i in range(25)]
    colours = plots.feature_palette(many)
    assert len({tuple(np.round(c, 6)) for c in colours.values()}) == 25
    assert list(plots.feature_palette(many[:12]).values()) == list(colours.values())[:12]


@pytest.fixture
def history() -> xr.Dataset:
    rng = np.random.default_rng(3)
    tasks, feats = np.arange(1, 6), ["PosUM", "Items", "PosDR", "PosML"]
    delta = rng.normal(0.03, 0.01, (5, 4))
    return xr.Dataset(
        {
            "delta": (("task", "feature"), delta),
            "delta_sd": (("task", "feature"), 0.01 / np.sqrt(tasks)[:, None] * np.ones((5, 4))),
            "omega": ("task", delta.mean(axis=1)),
        },
        coords={"task": tasks, "feature": feats},
    )


def _line_colours(ax, prefix: str) -> dict[str, tuple]:
    return {
        line.get_gid().removeprefix(prefix): to_rgb(line.get_color())
        for line in ax.get_lines()
        if isinstance(line, Line2D) and (line.get_gid() or "").startswith(prefix)
    }


def test_plot_history_keeps_a_feature_colour_across_panels_and_calls(history):
    _, axes = plt.subplots(1, 3, layout="constrained")
    plots.plot_history(history, ax=axes[0])
    plots.plot_history(history, ax=axes[1], variable="delta_sd")
    reordered = history.isel(feature=[3, 1, 0, 2])
    plots.plot_history(reordered, ax=axes[2])
    left = _line_colours(axes[0], "delta:")
    right = _line_colours(axes[1], "delta_sd:")
    again = _line_colours(axes[2], "delta:")
    palette = plots.feature_palette()
    assert set(left) == set(history["feature"].values)
    for f in left:
        assert left[f] == right[f] == again[f] == pytest.approx(to_rgb(palette[f]))
    np.testing.assert_array_equal(
        axes[1].get_lines()[0].get_ydata(), history["delta_sd"].sel(feature="PosUM").values
    )
    assert axes[1].get_ylabel() == "sd of Δ_f"


def test_plot_history_refuses_what_the_history_lacks(history):
    with pytest.raises(ValueError, match="delta_sd"):
        plots.plot_history(history.drop_vars("delta_sd"), variable="delta_sd")
    with pytest.raises(ValueError, match="variable"):
        plots.plot_history(history, variable="omega")


def test_plot_history_legend_is_beside_the_axes(history):
    ax = plots.plot_history(history)
    ax.figure.canvas.draw()
    box = ax.get_legend().get_window_extent().transformed(ax.transAxes.inverted())
    assert box.x0 >= 1, box
    ticks = ax.get_xticks()
    np.testing.assert_array_equal(ticks, np.round(ticks))


# --- one colour-blind-safe colour per prior and learner ---------------------------------

# Machado, Oliveira & Fernandes (2009), severity 1: linear-RGB matrices simulating each
# dichromacy (the matrices of colorspacious and DaltonLens).
_CVD = {
    "normal": np.eye(3),
    "protanopia": np.array([[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216],
                            [-0.003882, -0.048116, 1.051998]]),
    "deuteranopia": np.array([[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413],
                              [-0.011820, 0.042940, 0.968881]]),
    "tritanopia": np.array([[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602],
                            [0.004733, 0.691367, 0.303900]]),
}  # fmt: skip
#: Least CIE76 colour difference between two colours of one figure, under every simulation:
#: seaborn's "colorblind" colours as Fig. 2 used them (φ1/φ3 at 12.6 under deuteranopia) fail.
MIN_DELTA_E = 15.0


def _lab(rgb, cvd: str = "normal") -> np.ndarray:
    """CIELAB (D65) of an sRGB colour as seen under ``cvd``."""
    c = np.asarray(to_rgb(rgb), dtype=float)
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    lin = np.clip(_CVD[cvd] @ lin, 0, 1)
    xyz = np.array([[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750],
                    [0.0193339, 0.1191920, 0.9503041]]) @ lin  # fmt: skip
    t = xyz / np.array([0.95047, 1.0, 1.08883])
    f = np.where(t > (6 / 29) ** 3, np.cbrt(t), t / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def _least_delta_e(colours) -> tuple[float, str]:
    colours = list(colours)
    worst = (np.inf, "")
    for cvd in _CVD:
        labs = [_lab(c, cvd) for c in colours]
        for i in range(len(labs)):
            for j in range(i + 1, len(labs)):
                worst = min(worst, (float(np.linalg.norm(labs[i] - labs[j])), cvd))
    return worst


def test_least_delta_e_is_a_colour_distance():
    # the check itself: black and white are far apart, a colour is at 0 from itself
    assert _least_delta_e(["#000000", "#ffffff"])[0] == pytest.approx(100.0, abs=0.01)
    assert _least_delta_e(["#D55E00", "#D55E00"])[0] == 0.0
    # red and green, far apart to normal vision, come together under deuteranopia
    d, cvd = _least_delta_e(["#cc3333", "#559900"])
    assert cvd in ("protanopia", "deuteranopia") and d < MIN_DELTA_E
    assert np.linalg.norm(_lab("#cc3333") - _lab("#559900")) > 3 * MIN_DELTA_E


# every set of names that shares one figure: Fig. 2 on φ4 and on phi5x5, Fig. 3 with
# phi5x5, Fig. 4's learners, the keydoor domain's priors
FIGURE_NAMES = [
    ["uniform", "phi1", "phi2", "phi3", "phi4", "phi4_pooled"],
    ["uniform", "phi1", "phi2", "phi3", "phi4", "phi5x5_pooled"],
    ["phi1", "phi2", "phi3", "phi4", "phi5x5"],
    ["uniform", "full", "adaptive"],
    ["uniform", "here", "cross", "local", "all"],
]


@pytest.mark.parametrize("names", FIGURE_NAMES)
def test_prior_colours_of_a_figure_stay_apart_under_colour_vision_deficiencies(names):
    palette = plots.prior_palette(names)
    assert list(palette) == names
    distance, cvd = _least_delta_e(palette.values())
    assert distance >= MIN_DELTA_E, f"two colours of {names} at ΔE {distance:.1f} ({cvd})"


def test_every_colour_of_the_palette_stays_apart_from_every_other():
    distinct = set(plots.PRIOR_COLORS.values())
    assert distinct <= set(plots.OKABE_ITO.values())
    assert len(distinct) == 8  # the full, colour-blind-safe set of Okabe and Ito
    distance, cvd = _least_delta_e(distinct)
    assert distance >= MIN_DELTA_E, (distance, cvd)


def test_a_learner_has_its_priors_colour_and_other_names_free_ones():
    c = plots.prior_palette(["uniform", "phi4", "full", "adaptive"])
    assert c["full"] != c["phi4"]  # never the same colour within one figure ...
    alone = plots.prior_palette(["uniform", "full", "adaptive"])
    prior = plots.prior_palette(["uniform", "phi4"])
    assert alone["full"] == prior["phi4"] and alone["uniform"] == prior["uniform"]  # ... else so
    keydoor = plots.prior_palette(["uniform", "here", "cross", "local", "all"])
    sets = plots.prior_palette(["here", "cross", "local", "all"])
    assert all(keydoor[k] == sets[k] for k in sets)  # a set keeps its colour without uniform
    assert to_rgb("#000000") not in sets.values()  # black is the uniform prior's alone
    many = plots.prior_palette([f"set{i}" for i in range(12)])
    assert len(set(many.values())) == 12


def _bar_colours(ax) -> dict[str, tuple]:
    handles, labels = ax.get_legend_handles_labels()
    return {label: to_rgb(h.patches[0].get_facecolor())
            for h, label in zip(handles, labels, strict=True)}  # fmt: skip


def test_every_figure_draws_a_prior_in_its_palette_colour(fig2_ds, fig4_ds):
    palette = plots.prior_palette(PRIORS)
    lines = _line_colours(plots.plot_fig2(fig2_ds), "center:")
    assert lines == {p: pytest.approx(palette[p]) for p in PRIORS}
    fig3 = xr.Dataset(
        {"plugin": (("feature_set", "feature"), np.full((4, 10), 0.05))},
        coords={"feature_set": PRIORS[1:], "feature": list(FEATURES)},
    )
    bars = _bar_colours(plots.plot_fig3(fig3))
    assert bars == {plots.LABELS[p]: pytest.approx(palette[p]) for p in PRIORS[1:]}
    learners = _line_colours(plots.plot_fig4(fig4_ds), "center:")
    assert learners["uniform:start"] == learners["uniform:end"] == pytest.approx(
        palette["uniform"]
    )
    assert learners["full:start"] == pytest.approx(palette["phi4"])  # the prior over all ten
    assert len({learners[f"{m}:start"] for m in LEARNERS}) == 3


# --- the return axis is labelled with the scale it draws ----------------------------------


def _returns_ds(values: np.ndarray) -> xr.Dataset:
    """Fig. 4's layout with the given (run, task) values for every learner and phase."""
    data = np.broadcast_to(values[None, :, :, None], (3, *values.shape, 2))
    return xr.Dataset(
        {"returns": (("learner", "run", "task", "phase"), data)},
        coords={"learner": LEARNERS, "task": np.arange(1, values.shape[1] + 1),
                "phase": PHASES},
    )  # fmt: skip


def _data_y(ax, y: float) -> float:
    """Screen height of the data value ``y``."""
    return float(ax.transData.transform((0.0, y))[1])


@pytest.mark.parametrize("figure_name", ["fig2", "fig4"])
def test_all_negative_returns_are_drawn_and_labelled_as_a_log_scale(figure_name):
    rng = np.random.default_rng(4)
    values = -np.exp(rng.uniform(np.log(2500.0), np.log(150000.0), (5, 6)))  # all < -2000
    ds = _returns_ds(values)
    if figure_name == "fig2":
        ds = xr.Dataset({"returns": (("prior", "run", "episode"),
                                     np.broadcast_to(values, (5, *values.shape)))},
                        coords={"prior": PRIORS, "episode": np.arange(1, 7)})  # fmt: skip
    ax = _plot(figure_name, ds)
    ax.figure.canvas.draw()
    bottom, top = ax.get_ylim()
    # what is drawn: every line in view, no linear part, equal ratios as equal steps (log)
    drawn = np.concatenate([line.get_ydata() for line in ax.get_lines()])
    assert bottom < drawn.min() and drawn.max() < top <= -100
    step = _data_y(ax, -2000.0) - _data_y(ax, -20000.0)
    assert _data_y(ax, -20000.0) - _data_y(ax, -200000.0) == pytest.approx(step)
    label = ax.get_ylabel()
    assert "log scale" in label and "negative" in label
    assert "linear" not in label and "±100" not in label


def test_returns_crossing_zero_are_labelled_with_the_linear_part_in_view():
    runs = np.array([-30000.0, -3000.0, -300.0, 200.0, 400.0])  # each task's runs
    ax = plots.plot_fig4(_returns_ds(np.repeat(runs[:, None], 4, axis=1)), band="quantile")
    bottom, top = ax.get_ylim()
    assert bottom < -100 < top  # the linear part (±100) is at least partly in view
    assert ax.get_yscale() == "symlog" and "linear within ±100, log scale beyond" in (
        ax.get_ylabel()
    )
    # linear within ±100: equal differences are equal steps
    up, down = _data_y(ax, 50.0) - _data_y(ax, 0.0), _data_y(ax, 0.0) - _data_y(ax, -50.0)
    assert up == pytest.approx(down)


def test_small_returns_get_a_linear_axis_labelled_so():
    values = np.linspace(-80.0, 60.0, 30).reshape(5, 6)
    ax = plots.plot_fig4(_returns_ds(values))
    assert ax.get_yscale() == "linear"
    assert "linear scale" in ax.get_ylabel() and "log" not in ax.get_ylabel()
