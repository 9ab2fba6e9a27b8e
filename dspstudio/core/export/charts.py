"""PNG charts of experiments: a radar of mean objectives per method, convergence curves."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dspstudio.core.experiments import MethodSummary
from dspstudio.core.plan_settings import OBJECTIVES

RATE_LABELS = ("feasible", "stable", "available")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def radar_chart(methods: list[MethodSummary], path: Path) -> Path:
    """Mean of each objective per method on a radar (smaller area is better); writes a PNG."""
    plt = _pyplot()
    angles = np.linspace(0, 2 * np.pi, len(OBJECTIVES), endpoint=False)
    closed = np.append(angles, angles[0])
    fig = plt.figure(figsize=(9, 6.5))
    ax = fig.add_subplot(projection="polar")
    colours = plt.get_cmap("tab20")
    for i, m in enumerate(methods):
        v = np.append(m.mean, m.mean[0])
        style = "-" if i < 10 else "--"
        ax.plot(closed, v, style, label=m.name, linewidth=1.4, color=colours(i % 20))
    ax.set_xticks(angles)
    ax.set_xticklabels(OBJECTIVES)
    ax.set_ylim(0, 1)
    ax.set_title("mean objectives of the best sequences (smaller is better)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.12, 1.05), fontsize=8)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def convergence_chart(methods: list[MethodSummary], path: Path) -> Path:
    """Per method: constraint-satisfaction rates and population-mean objectives over the
    generations, mean over iterations with a +-std band; writes a PNG."""
    plt = _pyplot()
    n = len(methods)
    fig, axes = plt.subplots(n, 2, figsize=(10, 2.2 * n), squeeze=False, sharex=True)
    for row, m in enumerate(methods):
        g = np.arange(1, len(m.rates_mean) + 1)
        a_r, a_o = axes[row]
        for j, label in enumerate(RATE_LABELS):
            mu, sd = 100 * m.rates_mean[:, j], 100 * m.rates_std[:, j]
            a_r.plot(g, mu, label=label)
            a_r.fill_between(g, mu - sd, mu + sd, alpha=0.2)
        for j, label in enumerate(OBJECTIVES):
            mu, sd = m.obj_mean[:, j], m.obj_std[:, j]
            a_o.plot(g, mu, label=label)
            a_o.fill_between(g, mu - sd, mu + sd, alpha=0.2)
        a_r.set_ylabel(f"{m.name}\n%", fontsize=8)
        a_r.set_ylim(-5, 105)
        a_o.set_ylim(0, 1.05)
        if row == 0:
            a_r.set_title("constraint-satisfied sequences [%]")
            a_o.set_title("population mean of the objectives")
            a_r.legend(fontsize=7)
            a_o.legend(fontsize=7)
    axes[-1][0].set_xlabel("generation")
    axes[-1][1].set_xlabel("generation")
    fig.tight_layout()
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return Path(path)
