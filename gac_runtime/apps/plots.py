"""Plots people expect: one recorded episode, eval charts with Wilson intervals, tilt sweeps (matplotlib, Agg).

Every figure is titled, every line labelled, at print resolution (``DPI``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

DPI = 150
_SOURCE_COLOURS = {"base": None, "udp": "#c6dbef", "safe": "#fcbba1", "hold": "#d9d9d9"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a success rate k/n (95 % for z = 1.96), as fractions."""
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    d = 1.0 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, c - h), min(1.0, c + h)


def fisher_one_sided(a: int, n1: int, b: int, n2: int) -> float:
    """One-sided Fisher exact test: P(X >= a) for X hypergeometric, a of n1 successes in group 1 against b of n2 in
    group 2 with the margins fixed: how likely group 1 does at least this much better by chance alone."""
    k, n = a + b, n1 + n2
    return sum(math.comb(n1, x) * math.comb(n2, k - x) for x in range(a, min(n1, k) + 1)) / math.comb(n, k)


def _spans(t: np.ndarray, labels: np.ndarray):
    """(start, end, label) of each run of equal labels."""
    if len(t) == 0:
        return []
    cut = np.flatnonzero(np.diff(labels)) + 1
    starts, ends = np.r_[0, cut], np.r_[cut, len(t)]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    return [(float(t[a]), float(t[b - 1]) + dt, int(labels[a])) for a, b in zip(starts, ends)]


def episode_plot(ep, path: str | Path, task=None) -> str:
    """One recorded episode: e_G, the contact wrench, every gain (who set it shaded), depth against the success
    threshold (phases shaded). ``task``: its Task (default: loaded by the recording's task name)."""
    plt = _plt()
    fig = episode_figure(ep, task)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return str(path)


def episode_figure(ep, task=None):
    """The figure ``episode_plot`` saves."""
    from gac_runtime.control.task import recorded_task
    from gac_runtime.transport.gain_protocol import SOURCES

    plt = _plt()
    r = ep.records
    t = r["t"] - r["t"][0]
    if task is None:
        try:
            task = recorded_task(ep.meta)
        except Exception:  # noqa: BLE001 - a recording whose task file is gone still plots, without the depth panel
            task = None
    fig, axs = plt.subplots(5, 1, figsize=(11, 11), sharex=True)
    side = {"fontsize": 7, "loc": "upper left", "bbox_to_anchor": (1.08, 1.0), "borderaxespad": 0.0}  # beside, not on
    ax = axs[0]
    for i, a in enumerate("xyz"):
        ax.plot(t, r["e_G"][:, i] * 1e3, label=f"e_p,{a}")
    ax.set_ylabel("e_G position, mm")
    ax2 = ax.twinx()
    for i, a in enumerate("xyz"):
        ax2.plot(t, r["e_G"][:, 3 + i], "--", lw=0.8, label=f"e_R,{a}")
    ax2.set_ylabel("e_G rotation (--)")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, **side)
    ax = axs[1]
    for i, a in enumerate("xyz"):
        ax.plot(t, r["wrench"][:, i], label=f"F_{a}")
    force = np.linalg.norm(r["wrench"][:, :3], axis=1)
    ax.plot(t, force, "k", lw=1.2, label="|F|")
    limit = ep.meta.get("max_force_n")
    if limit and limit <= 20.0 * max(float(force.max(initial=0.0)), 10.0):  # a stop far above would flatten the forces
        ax.axhline(limit, color="r", ls=":", label=f"force stop {limit:g} N")
    elif limit:
        ax.plot([], [], color="r", ls=":", label=f"force stop {limit:g} N (off the scale)")
    ax.set_ylabel("T_e force, N (tool axes)")
    peak = float(np.abs(r["wrench"][:, :3]).max(initial=0.0))
    if 0.0 < peak < 1.0:  # a light contact: the panel's scale is the signal's, not MuJoCo's noise floor's
        ax.set_ylim(-1.15 * peak, 1.15 * peak)
    ax.legend(**side)
    ax = axs[2]
    for i, a in enumerate("xyz"):
        ax.plot(t, r["wrench"][:, 3 + i], label=f"M_{a}")
    ax.set_ylabel("T_e torque, N m")
    ax.legend(**side)
    ax = axs[3]
    for start, end, s in _spans(t, r["source"]):
        colour = _SOURCE_COLOURS.get(SOURCES[s] if s < len(SOURCES) else "base")
        if colour:
            ax.axvspan(start, end, color=colour, alpha=0.6, lw=0)
    for i, a in enumerate("xyz"):
        ax.semilogy(t, r["kp"][:, i], label=f"K_p,{a}")
    for i, a in enumerate("xyz"):
        ax.semilogy(t, r["kr"][:, i], "--", label=f"K_R,{a}")
    ax.set_ylabel("stiffness (N/m; N m/rad --)")
    used = sorted({SOURCES[s] for s in np.unique(r["source"]) if s < len(SOURCES)})
    ax.legend(**side, title="gain source: " + ", ".join(used) + "\n(udp shaded blue,\nsafe red, hold grey)",
              title_fontsize=7)
    ax = axs[4]
    names = ep.meta.get("phases") or []  # the schedule's phase names (recordings before 0.2: the index only)
    for start, end, ph in _spans(t, r["phase"]):
        ax.axvspan(start, end, color=f"C{ph % 10}", alpha=0.12, lw=0)
        ax.text(start, 0.02, names[ph] if ph < len(names) else f"phase {ph}", transform=ax.get_xaxis_transform(), fontsize=8)
    if task is not None:
        depth = np.array([task.insertion(g)[0] for g in r["g"]]) * 1e3
        ax.plot(t, depth, "k", label="depth into the hole")
        ax.axhline(task.cfg.success.min_depth_m * 1e3, color="g", ls=":",
                   label=f"success depth {task.cfg.success.min_depth_m * 1e3:g} mm")
        ax.legend(**side)
    ax.set_ylabel("depth, mm")
    ax.set_xlabel("t since the recording started, s")
    outcome = ep.outcome or {}
    verdict = "success" if ep.success else outcome.get("stop_reason", "incomplete")
    mark = outcome.get("operator_mark")
    fig.suptitle(f"{ep.meta.get('task')} · {str(ep.meta.get('law', '')).upper()} · seed {ep.meta.get('seed')} · "
                 f"{outcome.get('gain_source', ep.meta.get('gain_source'))}: {verdict}"
                 + (f" (operator: {'success' if mark else 'failure'})" if mark is not None else "")
                 + f"\n{Path(ep.path).name}, {len(r)} ticks", fontsize=10)
    fig.tight_layout()
    return fig


def bar_chart(summary: dict, path: str | Path, title: str | None = None, reference: dict | None = None) -> None:
    """Methods side by side per task: success %, Wilson 95 % intervals, value labels; 0 % drawn, task names.

    ``reference``: {method: {task: percent}} drawn as a black x on each bar (e.g. the paper's numbers)."""
    plt = _plt()
    tasks, methods = summary["tasks"], list(summary["results"])
    names = [Path(t).stem for t in tasks]
    x = np.arange(len(tasks))
    w = 0.8 / max(1, len(methods))
    fig, ax = plt.subplots(figsize=(max(6.5, 1.6 * len(tasks) + 1), 4.2))
    for i, m in enumerate(methods):
        r = summary["results"][m]
        k = np.array([r[t]["successes"] for t in tasks])
        n = np.array([r[t]["trials"] for t in tasks])
        rate = 100.0 * k / np.maximum(n, 1)
        lo_hi = np.array([wilson_interval(int(a), int(b)) for a, b in zip(k, n)]) * 100.0
        xs = x + (i - (len(methods) - 1) / 2) * w
        bars = ax.bar(xs, np.maximum(rate, 0.8), w, label=m, color=f"C{i}")  # a sliver at 0 %: visible
        # clipped at 0: at 0 % and 100 % the interval's end equals the rate but for rounding (1e-14 below it)
        yerr = np.maximum([rate - lo_hi[:, 0], lo_hi[:, 1] - rate], 0.0)
        ax.errorbar(xs, rate, yerr=yerr, fmt="none", ecolor="k", capsize=3, lw=1)
        for b, v in zip(bars, rate):
            ax.text(b.get_x() + b.get_width() / 2, min(v, 100) + 2, f"{v:.0f}", ha="center", va="bottom", fontsize=7)
        ref = (reference or {}).get(m, {})
        pts = [(xx, ref[t]) for xx, t in zip(xs, tasks) if t in ref]
        if pts:
            ax.scatter(*zip(*pts), marker="x", color="k", s=30, zorder=5, label="paper" if i == 0 else None)
    ax.set_xticks(x, names)
    ax.set_ylabel("success %")
    ax.set_ylim(0, 112)
    n = summary.get("trials_per_task")
    ax.set_title(title or f"{', '.join(methods)}: {n} trials per task (bars: Wilson 95 % intervals)", fontsize=9)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # beside the axes: no bar hidden
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def sweep_plot(sweeps: dict | list[dict], path: str | Path) -> None:
    """Success against tilt, one line per method, Wilson bands, trial count in the title; angles where the hole could
    not be reached are marked unreachable, not plotted as failures."""
    plt = _plt()
    sweeps = [sweeps] if isinstance(sweeps, dict) else sweeps
    fig, ax = plt.subplots(figsize=(8, 3.8))
    unreachable_any = False
    for i, s in enumerate(sweeps):
        angles = s["angles_deg"]
        unreach = {d["angle_deg"] for d in s.get("details", []) if d.get("stop_reason") == "unreachable"}
        ok = [a for a in angles if a not in unreach]
        k = [s["results"][a]["successes"] for a in ok]
        n = [s["results"][a]["trials"] for a in ok]
        rate = [100.0 * a / max(b, 1) for a, b in zip(k, n)]
        band = np.array([wilson_interval(a, b) for a, b in zip(k, n)]).reshape(-1, 2) * 100.0
        ax.plot(ok, rate, "o-", color=f"C{i}", label=s["method"])
        if len(ok):
            ax.fill_between(ok, band[:, 0], band[:, 1], color=f"C{i}", alpha=0.15)
        for a in sorted(unreach):
            ax.axvline(a, color="grey", ls=":", lw=1)
            unreachable_any = True
    if unreachable_any:
        ax.plot([], [], color="grey", ls=":", label="hole unreachable")
    trials = sorted({s["results"][a]["trials"] for s in sweeps for a in s["angles_deg"]})
    ax.set_title(f"success against hole tilt about {sweeps[0]['axis']}: {'/'.join(map(str, trials))} trials per angle "
                 "(bands: Wilson 95 %)", fontsize=9)
    ax.set_xlabel(f"hole tilt about {sweeps[0]['axis']}, deg")
    ax.set_ylabel("success %")
    ax.set_ylim(-5, 105)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
