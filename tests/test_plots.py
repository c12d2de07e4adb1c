"""Plots (issue 12): one recorded episode fully labelled, eval charts with Wilson intervals and 0 % visible, sweeps
with trial counts and unreachable angles marked, at print resolution."""

import subprocess
import sys

import pytest

from gac_runtime.apps import plots as P
from gac_runtime.data.dataset import Dataset


@pytest.fixture(scope="module")
def episode(recorded_sim):
    (ep,) = list(Dataset(recorded_sim).episodes())
    return ep


def test_wilson_interval_known_values():
    assert P.wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert P.wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert P.wilson_interval(50, 100) == pytest.approx((0.4038, 0.5962), abs=1e-4)


def test_an_episode_plot_has_every_panel_labelled(episode, tmp_path):
    fig = P.episode_figure(episode)
    axes = [a for a in fig.axes if a.get_ylabel()]
    labels = {a.get_ylabel() for a in axes}
    assert {"e_G position, mm", "T_e force, N (tool axes)", "T_e torque, N m", "depth, mm"} <= labels
    legend_text = {t.get_text() for a in fig.axes if a.get_legend() for t in a.get_legend().get_texts()}
    assert {"K_p,x", "K_p,z", "K_R,x", "K_R,z", "|F|", "success depth 16 mm", "force stop 150 N"} <= legend_text
    title = fig._suptitle.get_text()
    assert "default" in title and "GAC" in title and "success" in title
    # a stop no contact reaches (Table I drops them: 1e6 N) is named in the legend, not drawn: it would flatten the forces
    import copy

    dropped = copy.copy(episode)
    dropped.meta = {**episode.meta, "max_force_n": 1e6}
    fig = P.episode_figure(dropped)
    ax = next(a for a in fig.axes if a.get_ylabel() == "T_e force, N (tool axes)")
    assert "force stop 1e+06 N (off the scale)" in {t.get_text() for t in ax.get_legend().get_texts()}
    assert ax.get_ylim()[1] < 1e3
    out = tmp_path / "ep.png"
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "dataset", "plot", str(episode.path), "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    import matplotlib.image as mpimg

    assert mpimg.imread(out).shape[:2] == (11 * P.DPI, 11 * P.DPI)  # print resolution
    r = subprocess.run([sys.executable, "-m", "gac_runtime", "dataset", "plot", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2 and "not an episode file" in r.stderr and "Traceback" not in r.stderr


def test_the_episode_plot_reads_at_half_a_newton_with_its_legends_beside_and_its_phases_named(episode):
    """Issue 25: the force panel was scaled to the 150 N stop (a 0.5 N contact a flat line), the legends covered the
    curves, the phases read "phase 0/1"."""
    fig = P.episode_figure(episode)
    fig.canvas.draw()
    for ax in (a for a in fig.axes if a.get_legend() is not None):
        box, frame = ax.get_legend().get_window_extent(), ax.get_window_extent()
        assert box.x0 >= frame.x1, ax.get_ylabel()  # beside the panel, over no curve
    ax = next(a for a in fig.axes if a.get_ylabel() == "T_e force, N (tool axes)")
    peak = float(abs(episode.records["wrench"][:, :3]).max())
    assert 0 < peak < 1.0 and ax.get_ylim()[1] < 1.5 * peak  # the panel's scale is the contact's
    depth = next(a for a in fig.axes if a.get_ylabel() == "depth, mm")
    assert [t.get_text() for t in depth.texts] == ["approach", "insert"]  # the schedule's names, from the recording
    assert episode.meta["phases"] == ["approach", "insert"]


def test_the_eval_chart_shows_zero_percent_intervals_and_task_names(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    summary = {"tasks": ["default", "/x/configs/tasks/case1.yaml"], "trials_per_task": 20,
               "results": {"GAC+GCEV": {"default": {"successes": 20, "trials": 20}, "/x/configs/tasks/case1.yaml": {"successes": 19, "trials": 20}},
                           "CAC+CEV": {"default": {"successes": 20, "trials": 20}, "/x/configs/tasks/case1.yaml": {"successes": 0, "trials": 20}}}}
    figs = []
    monkeypatch.setattr(plt, "close", lambda fig: figs.append(fig))
    P.bar_chart(summary, tmp_path / "c.png")
    ax = figs[0].axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["default", "case1"]
    heights = [b.get_height() for b in ax.patches]
    assert min(heights) > 0  # the 0 % bar is drawn
    texts = [t.get_text() for t in ax.texts]
    assert texts.count("0") == 1 and "95" in texts and "100" in texts
    assert "20 trials per task" in ax.get_title() and "Wilson" in ax.get_title()
    assert len(ax.containers) >= 4  # bars and error bars of both methods


def test_a_sweep_marks_unreachable_angles_and_counts_trials(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    angles = [-135.0, -90.0, 0.0, 90.0, 135.0]
    s = {"method": "GAC+GCEV", "axis": "x", "angles_deg": angles,
         "results": {a: {"trials": 10, "successes": 0 if abs(a) > 100 else 10} for a in angles},
         "details": [{"angle_deg": a, "stop_reason": "unreachable"} for a in (-135.0, 135.0)]}
    figs = []
    monkeypatch.setattr(plt, "close", lambda fig: figs.append(fig))
    P.sweep_plot([s, {**s, "method": "GAC+CEV"}], tmp_path / "s.png")
    ax = figs[0].axes[0]
    line = ax.get_lines()[0]
    assert list(line.get_xdata()) == [-90.0, 0.0, 90.0]  # unreachable angles are not plotted as failures
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "hole unreachable" in legend and "GAC+CEV" in legend and "10 trials per angle" in ax.get_title()


def test_the_eval_chart_takes_every_count_and_draws_reference_marks(tmp_path):
    """100/100 and 0/100 made the 0.1 chart fail ('yerr' must not contain negative values: the Wilson bound is 1e-14
    off the rate); a reference (the paper's numbers) is drawn as marks."""
    tasks = ["default", "case1"]
    for n in (1, 7, 50, 100, 1000):
        for k in {0, 1, n // 2, n - 1, n}:
            summary = {"tasks": tasks, "trials_per_task": n,
                       "results": {"GIC+GCEV": {t: {"successes": k, "trials": n} for t in tasks}}}
            P.bar_chart(summary, tmp_path / f"c{n}_{k}.png", reference={"GIC+GCEV": {"default": 100, "case1": 99}})
            assert (tmp_path / f"c{n}_{k}.png").stat().st_size > 5000


def test_fisher_one_sided_against_hand_values():
    from math import comb

    from gac_runtime.apps.plots import fisher_one_sided

    assert fisher_one_sided(6, 6, 0, 6) == pytest.approx(1 / 924)  # C(6,6) C(6,0) / C(12,6)
    assert fisher_one_sided(5, 6, 1, 6) == pytest.approx((comb(6, 5) * comb(6, 1) + 1) / 924)
    assert fisher_one_sided(3, 6, 3, 6) == pytest.approx(sum(comb(6, x) * comb(6, 6 - x) for x in range(3, 7)) / 924)
    assert fisher_one_sided(0, 6, 6, 6) == pytest.approx(1.0)  # at least nothing: certain
