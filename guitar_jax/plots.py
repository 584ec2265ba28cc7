"""Learning curves of a run folder (curves.png)."""

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display on training machines
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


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
    for name, value in references.items():
        if value is None or not np.isfinite(value):
            continue
        color, ls = styles.get(name, ("gray", "-."))
        ax.axhline(value, color=color, linestyle=ls, label=f"{name} ({value:.0f})")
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
