"""Learning curves of a run folder (curves.png)."""

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display on training machines
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from guitar_jax.score_format import score_decimals  # noqa: E402


def learning_curve(run_dir: Path, references: dict[str, float], title: str) -> Path:
    """Plots eval/return (mean and s.e. over seeds) against env steps with reference lines."""
    rows = [json.loads(line) for line in (Path(run_dir) / "metrics.jsonl").read_text().splitlines() if line]
    rows = [r for r in rows if "eval/returns" in r]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    if rows:
        steps = np.array([r["train/env_steps"] for r in rows])
        returns = np.array([r["eval/returns"] for r in rows])  # [evals, seeds]
        mean = returns.mean(axis=1)
        se = returns.std(axis=1, ddof=1) / np.sqrt(returns.shape[1]) if returns.shape[1] > 1 else 0 * mean
        ax.plot(steps, mean, color="C0", label=f"learner ({returns.shape[1]} seed{'s' * (returns.shape[1] > 1)})")
        ax.fill_between(steps, mean - se, mean + se, color="C0", alpha=0.25)
    styles = {"expert": ("k", "--"), "pi*": ("C2", "--"), "bc": ("C1", ":"), "random": ("C3", ":")}
    dec = score_decimals(references.values())
    for name, value in references.items():
        if value is None or not np.isfinite(value):
            continue
        color, ls = styles.get(name, ("gray", "-."))
        ax.axhline(value, color=color, linestyle=ls, label=f"{name} ({value:.{dec}f})")
    ax.set_xlabel("env steps")
    ax.set_ylabel("ground-truth return")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(run_dir) / "curves.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def comparison_curves(run_dir: Path, curves: dict, offline: dict, references: dict[str, float], title: str) -> Path:
    """curves.png of a comparison run, two panels: per algorithm the IQM over seeds with its 95%
    stratified-bootstrap interval (rliable, guitar_jax/stats.py) against env steps per learner and
    against the run's wall-clock (one program trains every member: they share it); offline
    baselines (BC) as horizontal lines with their interval, references as dashed lines.

    curves: {algo: (env steps [P], returns [P, seeds], wall-clock s [P])}; offline: {algo: {"iqm", "iqm_ci95"}}."""
    from guitar_jax.stats import iqm_curve  # rliable's import is slow; only comparison runs need it

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    for n, (algo, (steps, returns, walls)) in enumerate(curves.items()):
        point, lo, hi = iqm_curve(np.asarray(returns).T)
        for ax, x in zip(axes, (steps, np.asarray(walls) / 60)):
            ax.plot(x, point, color=f"C{n}", label=f"{algo} (IQM, {returns.shape[1]} seeds)")
            ax.fill_between(x, lo, hi, color=f"C{n}", alpha=0.2)
    styles = {"expert": ("k", "--"), "pi*": ("C7", "--"), "random": ("C3", ":")}
    dec = score_decimals([*references.values(), *(s["iqm"] for s in offline.values())])
    for ax in axes:
        for n, (algo, s) in enumerate(offline.items(), start=len(curves)):
            ax.axhline(s["iqm"], color=f"C{n}", linestyle="-.", label=f"{algo} ({s['iqm']:.{dec}f})")
            ax.axhspan(*s["iqm_ci95"], color=f"C{n}", alpha=0.1)
        for name, value in references.items():
            if name == "bc" or value is None or not np.isfinite(value):
                continue
            color, ls = styles.get(name, ("gray", "-."))
            ax.axhline(value, color=color, linestyle=ls, linewidth=1, label=f"{name} ({value:.{dec}f})")
        ax.grid(alpha=0.3)
    axes[0].set_xlabel("env steps per learner")
    axes[1].set_xlabel("wall-clock of the run (min, setup and compiles included)")
    axes[0].set_ylabel("ground-truth return")
    axes[0].legend(loc="best", fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path = Path(run_dir) / "curves.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
