"""Every figure the project writes: a title, axes with units, a legend matching what is drawn.

Each writer is run on small data and its figure inspected: the title is not
empty, each axis label names a unit (``[m]``, ``(unitless)``, ``rad/s`` ...)
or is a count, the legend's entries are drawn artists with distinct styles,
and the specific faults once found in the pictures stay fixed (a log axis
stretched to 1e-13 by a zero start, ``fast_all`` hidden under ``fast_snap``,
reproductions sharing one legend colour, a note over a bar, ``x``/``y``
without units, a 4,253 pt wide diagram, a replay without a legend).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import matplotlib.colors as mcolors  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from seds_drake.ds.seds import random_stable_seds  # noqa: E402

_UNIT = re.compile(r"\[[^\]]+\]|\([^)]*\)|rad|m/s")
_COUNT = re.compile(r"^number of ")


# ----------------------------------------------------------------------------- checks
def _title(fig) -> str:
    sup = fig.get_suptitle()
    return sup or " ".join(ax.get_title() for ax in fig.axes if ax.get_title())


def _data_axes(fig):
    """Axes that plot data (not colour bars, not switched off)."""
    bars = {getattr(im.colorbar, "ax", None) for ax in fig.axes for im in ax.collections}
    bars |= {getattr(im.colorbar, "ax", None) for ax in fig.axes for im in ax.images}
    return [ax for ax in fig.axes if (ax.axison or ax.name == "3d") and ax not in bars
            and ax.get_label() != "<colorbar>"]


def _check_labels(ax, axes=("x", "y")):
    for which in axes:
        label = getattr(ax, f"get_{which}label")()
        if not label and which in "xy":
            shared = getattr(ax, f"get_shared_{which}_axes")().get_siblings(ax)
            if any(getattr(a, f"get_{which}label")() for a in shared):
                continue  # a shared axis is labelled once
        assert label, f"{which} axis without a label in {ax.get_title()!r}"
        assert _UNIT.search(label) or _COUNT.match(label), f"{label!r} names no unit"


def _style(handle):
    if hasattr(handle, "patches"):  # a bar chart's container
        handle = handle.patches[0]
    colour = handle.get_color() if hasattr(handle, "get_color") else handle.get_facecolor()
    if isinstance(colour, np.ndarray) and colour.ndim == 2:
        colour = colour[0]
    linestyle = handle.get_linestyle() if hasattr(handle, "get_linestyle") else None
    marker = handle.get_marker() if hasattr(handle, "get_marker") else None
    return (type(handle).__name__, mcolors.to_hex(colour), str(linestyle), str(marker))


def _check_legend(ax, legend=None):
    """The legend lists every labelled artist of ``ax`` once, each in its own style."""
    legend = legend or ax.get_legend()
    assert legend is not None, f"no legend in {ax.get_title()!r}"
    handles, labels = ax.get_legend_handles_labels()
    shown = [t.get_text() for t in legend.get_texts()]
    if not labels:  # a legend of proxy artists: each in the colour of something drawn
        drawn = _drawn_colours(ax)
        for handle, text in zip(legend.legend_handles, shown, strict=True):
            assert _style(handle)[1] in drawn, f"legend entry {text!r} matches nothing drawn"
        handles, labels = legend.legend_handles, shown
    assert shown and set(shown) <= set(labels), (shown, labels)
    assert len(set(shown)) == len(shown), f"repeated legend entries {shown}"
    styles = [_style(h) for h, label in zip(handles, labels, strict=True) if label in shown]
    assert len(set(styles)) == len(styles), f"legend entries share a style: {shown} {styles}"
    return shown


def _drawn_colours(ax) -> set[str]:
    colours = set()
    for artist in [*ax.lines, *ax.patches]:
        for get in ("get_color", "get_facecolor", "get_markerfacecolor"):
            if hasattr(artist, get):
                colours.add(mcolors.to_hex(getattr(artist, get)()))
    for artist in ax.collections:
        for rgba in [*artist.get_edgecolor(), *artist.get_facecolor()]:
            colours.add(mcolors.to_hex(rgba))
    return colours


def _check_figure(fig, legends=1):
    assert _title(fig).strip(), "figure without a title"
    axes = _data_axes(fig)
    assert axes
    for ax in axes:
        _check_labels(ax, ("x", "y", "z") if ax.name == "3d" else ("x", "y"))
    with_legend = [ax for ax in axes if ax.get_legend() is not None]
    if fig.legends:
        with_legend.append(axes[0])
    assert len(with_legend) >= legends, "no legend"
    for ax in with_legend:
        _check_legend(ax, ax.get_legend() or fig.legends[0])


@pytest.fixture
def captured(monkeypatch):
    """Replace ``save_figure`` in a module by a recorder of the figure it is given."""
    figures = []

    def patch(module):
        monkeypatch.setattr(module, "save_figure", lambda fig, path, **_: figures.append(fig))
        return figures

    return patch


# ----------------------------------------------------------------------------- demonstrations
def _demos(n=4, dim=3):
    from seds_drake.data.demonstration import Demonstration

    t = np.linspace(0.0, 1.0, 50)
    rng = np.random.default_rng(0)
    out = []
    for _ in range(n):
        start = rng.uniform(-0.3, 0.3, dim)
        x = start[None, :] * (1 - t[:, None]) ** 2
        out.append(Demonstration(t=t, x=x, x_dot=np.gradient(x, t, axis=0)))
    return out


@pytest.mark.parametrize("view", ["top", "side", "3d"])
def test_demonstrations_plot(view):
    from seds_drake.reporting.plotting import plot_demonstrations

    fig, ax = plot_demonstrations(_demos(), view=view)
    _check_figure(fig)
    shown = _check_legend(ax)
    assert "attractor" in shown and any("demonstrations (4" in s for s in shown)
    fig2, _ = plot_demonstrations(_demos(2, 2), unit="mm", arrows=False)
    _check_figure(fig2)
    assert "[mm]" in fig2.axes[0].get_xlabel()


def test_streamlines_plot():
    import matplotlib.pyplot as plt

    from seds_drake.ds.rollout import plot_streamlines

    model = random_stable_seds(2, 2, 0)
    demos = [np.linspace([0.4, 0.3], model.attractor_, 20)]
    fig, ax = plt.subplots()
    plot_streamlines(model, ax=ax, demonstrations=demos, resolution=20, unit="mm")
    _check_figure(fig)
    assert _check_legend(ax) == ["demonstrations", "attractor"]
    assert "[mm]" in ax.get_xlabel()
    assert any("mm/s" in a.get_ylabel() for a in fig.axes)  # the speed colour bar
    plt.close(fig)


# ----------------------------------------------------------------------------- closed loop
def _results(labels=("fast_velocity_only", "fast_all", "fast_snap"), n=5):
    from seds_drake.diagrams.reaching.simulate import ReachingRun

    t = np.linspace(0.0, 1.0, 201)
    target = np.array([0.4, -0.3, 0.1])
    out = {}
    for k, label in enumerate(labels):
        decay = np.exp(-8 * t)[:, None]
        tcp = target + (np.array([-0.2, -0.3, 0.05]) * decay) * (1 + 1e-3 * k)
        ref = np.sin(np.outer(t, np.arange(1, n + 1)))
        # The tracking error starts at exactly 0 (1e-13 after round-off), then is O(0.1 - 1).
        err = 1e-13 + 0.1 * (1 - np.exp(-50 * t))[:, None] * (1 + 0.1 * k)
        signals = {
            "tcp_position": tcp,
            "tcp_velocity": np.gradient(tcp, t, axis=0),
            "link_state": np.hstack([ref, ref + err]),
            "link_acceleration": 10 * (ref + err),
            "link_jerk": 100 * (ref + err),
            "joint_velocity_reference": ref,
            "joint_acceleration_reference": 10 * ref,
            "joint_jerk_reference": 100 * ref,
        }
        run = ReachingRun(t=t, signals=signals, target_history=[(0.0, target)], wall_time_s=0.0)
        thesis = {"peak_tcp_speed_m_s": 1.63} if label == "fast_all" else {}
        out[label] = SimpleNamespace(run=run, scenario=SimpleNamespace(thesis=thesis), metrics={})
    return out


def test_tcp_comparison_shows_fast_all_beside_fast_snap(captured):
    from seds_drake.diagrams import report

    figures = captured(report)
    report.plot_tcp_comparison(_results(), "unused.png")
    fig = figures[0]
    _check_figure(fig, legends=2)
    for ax in fig.axes:
        lines = {line.get_label().split(" ")[0]: line for line in ax.get_lines()
                 if not line.get_label().startswith("_")}
        a, s = lines["fast_all"], lines["fast_snap"]
        assert a.get_linestyle() != s.get_linestyle()
        assert a.get_color() != s.get_color()
        # fast_snap drawn above fast_all is thinner, so fast_all shows on both sides of it
        assert s.get_zorder() > a.get_zorder() and a.get_linewidth() > s.get_linewidth()


def test_joint_errors_title_units_and_log_floor(captured):
    from seds_drake.diagrams import report

    figures = captured(report)
    results = _results()
    report.plot_joint_errors(results, "unused.png")
    fig = figures[0]
    _check_figure(fig)
    assert "joint" in _title(fig).lower()
    for ax in fig.axes:
        assert "joint" in ax.get_ylabel()
        assert ax.get_yscale() == "log"
        data = np.concatenate([line.get_ydata() for line in ax.get_lines()])
        assert data.min() < 1e-10  # the zero start is in the data ...
        low = ax.get_ylim()[0]
        p1 = np.percentile(data[data > 0], 1.0)
        # ... but the axis starts near the bulk of it, not 11 decades below
        assert 0.1 * p1 <= low <= p1


def test_run_styles_and_log_floor():
    from seds_drake.reporting.plotting import log_axis_floor, run_styles

    styles = run_styles(["a", "b", "c", "d", "e", "f"])
    pairs = {(s["color"], str(s["linestyle"])) for s in styles.values()}
    assert len(pairs) == 6
    assert log_axis_floor([0.0, -1.0, np.nan]) is None
    assert log_axis_floor(np.r_[1e-13, np.full(999, 2.0)]) == pytest.approx(1.0)


# ----------------------------------------------------------------------------- QuatDS
def test_quaternion_reproductions_each_have_a_legend_colour():
    from seds_drake.core import quaternion as Q
    from seds_drake.reporting.plotting import blank_figure
    from seds_drake.reporting.quat_plots import plot_quaternion_reproduction

    rng = np.random.default_rng(1)
    demos = [Q.normalize(rng.normal(size=(30, 4)).cumsum(axis=0)) for _ in range(3)]
    fig = plot_quaternion_reproduction(demos, demos, 0.1, fig=blank_figure((8, 7)),
                                       labels=["demonstration 0", "demonstration 4", "d8"])
    _check_figure(fig)
    shown = _check_legend(fig.axes[0])
    assert shown == ["reproduction from demonstration 0", "reproduction from demonstration 4",
                     "reproduction from d8", "demonstrations"]
    with pytest.raises(ValueError, match="labels"):
        plot_quaternion_reproduction(demos, demos, 0.1, fig=blank_figure(), labels=["a"])


# ----------------------------------------------------------------------------- jerk
def test_jerk_slices_have_units(captured):
    from seds_drake.reporting import jerk_plots

    figures = captured(jerk_plots)
    model = random_stable_seds(2, 2, rng=1)
    jerk_plots.plot_jerk_slices({"a": model, "b": model}, "unused.png", 0.2, n=11)
    fig = figures[0]
    _check_figure(fig, legends=2)
    for ax in _data_axes(fig):
        assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert any("m/s³" in ax.get_ylabel() for ax in fig.axes)  # the colour bars
    jerk_plots.plot_jerk_slices({"a": model}, "unused.png", 0.2, n=11, unit="mm")
    assert _data_axes(figures[1])[0].get_xlabel() == "x [mm]"


@pytest.mark.parametrize("limited", [False, True])
def test_jerk_map_units_and_legend(captured, limited):
    from seds_drake.ds.rollout import rollout
    from seds_drake.reporting import jerk_plots
    from seds_drake.studies import jerk_study as J

    figures = captured(jerk_plots)
    model = random_stable_seds(3, 3, rng=5)
    x0 = np.random.default_rng(3).uniform(-1.0, 1.0, size=(3, 3))
    demos = list(rollout(model, x0, dt=0.02, n_steps=30, method="rk4").x)
    jmap = J.jerk_map(model, demos, scale=5.0, max_speed=1.0, n=9)
    jerk_plots.plot_jerk_map(jmap, "unused.png", limited=limited)
    fig = figures[0]
    _check_figure(fig)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [
        "demonstrations (projected)", "Gaussian means", "attractor"]
    for ax in _data_axes(fig):
        assert re.search(r"\[m/s(\^[23])?\]", ax.get_title()), ax.get_title()


# ----------------------------------------------------------------------------- studies
def _overshoot_rows():
    rows = []
    for case in ("ideal", "torque limits x0.01", "springs x0.1"):
        for run in ("fast_velocity_only", "fast_all"):
            far = case.startswith("torque")
            rows.append({
                "case": case, "run": run,
                "diverged": "joint speed" if case == "springs x0.1" and run == "fast_all" else None,
                "max_overshoot_m": 0.3 if far else 0.001,
                "peak_tcp_speed_m_s": 2.9 if far else 1.1,  # a bar across the whole axes
                "final_error_m": 0.1 if far else 0.0002,
            })
    return rows


def test_overshoot_notes_clear_of_the_bars():
    import matplotlib.pyplot as plt

    from seds_drake.commands.study import _plot_overshoot

    fig = _plot_overshoot(_overshoot_rows())
    _check_figure(fig, legends=2)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    right = fig.axes[1]
    notes = [t for t in right.texts if t.get_text()]
    assert {t.get_text() for t in notes} >= {"diverged", "ends 100 mm away"}
    bars = [p.get_window_extent(renderer) for p in right.patches]
    for note in notes:
        box = note.get_window_extent(renderer)
        assert not any(box.overlaps(bar) for bar in bars), note.get_text()
    plt.close(fig)


def _random_start_result():
    runs, statuses = [], ["converged"] * 8 + ["joint limit", "not converged"]
    rng = np.random.default_rng(2)
    for status in statuses:
        runs.append({"status": status, "start_offset_m": rng.uniform(-0.2, 0.2, 3).tolist()})
    return {
        "runs": runs, "n_runs": 10, "converged": 8, "scale": 5.0, "max_speed_m_s": 0.35,
        "joint_speed_fraction": 0.8,
        "final_errors_m": [2e-4] * 8 + [float("nan"), 0.02],
        "convergence_times_s": [1.0 + 0.1 * k for k in range(8)] + [float("nan")] * 2,
    }


@pytest.mark.parametrize("name", ["_plot_final_errors", "_plot_convergence_times",
                                  "_plot_starts"])
def test_random_start_pictures(name):
    import matplotlib.pyplot as plt

    from seds_drake.commands import random_starts

    fig = getattr(random_starts, name)(_random_start_result())
    _check_figure(fig)
    plt.close(fig)


# ----------------------------------------------------------------------------- diagram, replay
def _reaching_diagram():
    from seds_drake.diagrams.reaching import ReachingConfig, build_reaching_diagram

    seds = random_stable_seds(3, 3, np.random.default_rng(0))
    return build_reaching_diagram(ReachingConfig(n_dof=5), seds, None, log=False).diagram


def test_diagram_summary_is_readable():
    from seds_drake.commands.draw_diagram import MAX_WIDTH_IN, full_dot, summary_dot

    diagram = _reaching_diagram()
    source = summary_dot(diagram, "Closed-loop reaching")
    assert 'label="Closed-loop reaching"' in source and f'size="{MAX_WIDTH_IN:g},' in source
    for system in diagram.GetSystems():  # every subsystem, and every wire, is drawn
        assert f"<B>{system.get_name()}</B>" in source
    assert source.count("->") >= len({(id(s), id(d)) for (d, _), (s, _) in
                                      diagram.connection_map().items()})
    full = full_dot(diagram)
    assert "rankdir=TB" in full and "rankdir=LR" not in full
    dot = shutil.which("dot")
    if dot is None:
        pytest.skip("Graphviz 'dot' not installed")
    svg = subprocess.run([dot, "-Tsvg"], input=source.encode(), capture_output=True,
                         check=True).stdout.decode()
    width, height = (float(v) for v in re.search(r'<svg width="([\d.]+)pt" height="([\d.]+)pt"',
                                                 svg).groups())
    assert width <= 72 * MAX_WIDTH_IN + 1 < 1500 and height < 1500


def test_replay_legend_names_the_drawn_colours():
    from seds_drake.diagrams import replay

    legend = replay.legend_html("Replay of fast_all")
    assert "Replay of fast_all" in legend
    for colour, text in replay.LEGEND:
        assert replay._css_colour(colour) in legend and text.split(":")[0] in legend
    assert {c for c, _ in replay.LEGEND} == {replay.TCP_COLOUR, replay.REFERENCE_COLOUR,
                                             replay.TARGET_COLOUR}
    page = SimpleNamespace(StaticHtml=lambda: "<html><body><div>scene</div></body></html>")
    html = replay.replay_html(page, "t")
    assert html.index("seds-drake-replay-legend") < html.index("</body>")


# ----------------------------------------------------------------------------- obstacles
_OBSTACLES = [
    {"name": "ball", "shape": "sphere", "center": [0.45, -0.2, 0.1], "radius": 0.05},
    {"name": "board", "shape": "box", "center": [0.25, -0.45, 0.05], "size": [0.1, 0.1, 0.04]},
]


def test_obstacle_paths_picture():
    import matplotlib.pyplot as plt

    from seds_drake.reporting.obstacle_plots import plot_obstacle_paths

    target = np.array([0.4, -0.3, 0.1])
    runs = []
    for k, status in enumerate(["converged", "converged", "collision"]):
        start = target + np.array([-0.2, -0.1 + 0.1 * k, 0.1])
        runs.append({"status": status,
                     "tcp_path_m": np.linspace(start, target, 20).tolist()})
    result = {"runs": runs, "n_runs": 3, "scale": 2.0, "target_m": target.tolist()}
    fig = plot_obstacle_paths(result, _OBSTACLES, margin_m=0.02, tcp_radius_m=0.03)
    _check_figure(fig)
    shown = _check_legend(fig.axes[1])
    assert {"converged (2)", "collision (1)", "target"} <= set(shown)
    plt.close(fig)


def test_obstacle_streamlines_picture():
    import matplotlib.pyplot as plt

    from seds_drake.reporting.obstacle_plots import plot_streamlines

    model = random_stable_seds(3, 3, 0)
    fig = plot_streamlines(model, _OBSTACLES, 0.02, 0.03, target=[0.4, -0.3, 0.1], n=15)
    _check_figure(fig)
    assert any("m/s" in ax.get_ylabel() for ax in fig.axes)  # the speed colour bar
    plt.close(fig)
