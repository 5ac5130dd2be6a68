"""Figures: the per-agent learning curve of a run (the paper's figures 8 and 9, readable at a glance)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd


def moving_average(values: pd.Series, window: int) -> pd.Series:
    """Trailing mean over up to ``window`` episodes (shorter at the start, so the curve starts at episode 0)."""
    return values.rolling(window, min_periods=1).mean()


def plot_learning_curve(episodes: pd.DataFrame, path: str | Path, title: str, window: int = 20) -> Path:
    """Score per episode per agent (faint) with its moving average (bold), and the spawn-crash share.

    :param episodes: rows of ``episodes.csv`` (episode, agent, algo, score, spawn_crash, ...)
    :param path: PNG to write
    :param title: figure title
    :param window: moving-average window in episodes
    """
    path = Path(path)
    fig, (ax, ax_crash) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, height_ratios=[3, 1], constrained_layout=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (agent, group) in enumerate(episodes.groupby("agent", sort=True)):
        group = group.sort_values("episode")
        color = colors[i % len(colors)]
        label = f"{agent} ({group['algo'].iloc[0]})"
        ax.plot(group["episode"], group["score"], color=color, alpha=0.25, linewidth=0.8)
        ax.plot(group["episode"], moving_average(group["score"], window), color=color, linewidth=2, label=label)
    joint = episodes.groupby("episode")["score"].mean()
    ax.plot(
        joint.index,
        moving_average(joint, window),
        color="black",
        linewidth=2.5,
        linestyle="--",
        label="mean over agents",
    )
    ax.set_ylabel(f"episode score\n(faint: per episode, bold: {window}-episode mean)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    crash = episodes.groupby("episode")[["crashed", "spawn_crash"]].mean()
    ax_crash.plot(crash.index, moving_average(crash["crashed"].astype(float), window), color="tab:red", label="crashed")
    ax_crash.plot(
        crash.index,
        moving_average(crash["spawn_crash"].astype(float), window),
        color="tab:gray",
        label="crashed in first step (spawn)",
    )
    ax_crash.set_ylim(-0.02, 1.02)
    ax_crash.set_ylabel("share of agents")
    ax_crash.set_xlabel("training episode")
    ax_crash.grid(alpha=0.3)
    ax_crash.legend(loc="upper right", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
