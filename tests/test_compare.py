"""Comparison runs (`--algo a,b,...`): the IRL algorithms as members of one sweep program, each
member with the metrics of its pair run alone; the run folder's tables, curves and resume."""

import json
import logging

import numpy as np
import pytest

from guitar_jax import compare, experiments, render
from guitar_jax import run as run_lib
from guitar_jax.config import ConfigError, diff
from guitar_jax.stats import iqm_interval

SETS = {"num_envs": 64, "disc_every": 10_240, "eval_every": 20_480, "eval_episodes": 8, "reference_episodes": 8,
        "disc.batch_size": 512, "bc.steps": 500}
CLI = ["--env", "pointmass", "--seeds", "2", "--steps", "40960", "--no-progress"] + \
    [a for k, v in SETS.items() for a in ("--set", f"{k}={v}")]


def test_algo_lists_are_parsed_and_bad_names_named():
    assert compare.parse_algos("guitar, mm,guitar") == ["guitar", "mm"]
    assert set(compare.parse_algos("all")) == {"guitar", "filter", "mm", "bc", "bc_mix"}
    with pytest.raises(ConfigError, match="unknown algorithm.*gutar.*valid: "):
        compare.parse_algos("gutar,mm")


def test_variants_are_members_that_differ_in_their_reset_keys_only():
    """guitar@alpha=0.25 is guitar's config with alpha 0.25 (over a --set alpha), one more member of
    the program; a variant of another key, of a BC baseline or without a value is refused, naming why."""
    assert compare.parse_algos("guitar,guitar @ alpha = 0.25,mm") == ["guitar", "guitar@alpha=0.25", "mm"]
    with pytest.raises(ConfigError, match="alpha is set twice"):
        compare.parse_algos("guitar@alpha=0.1@alpha=0.2")
    cfgs = compare.configs_for(["guitar", "guitar@alpha=0.25@reset=mix", "mm"], "pointmass", "cpu", {"alpha": "0.1"})
    assert (cfgs["guitar"].alpha, cfgs["guitar@alpha=0.25@reset=mix"].alpha) == (0.1, 0.25)
    assert cfgs["guitar@alpha=0.25@reset=mix"].algo == "guitar" and cfgs["guitar@alpha=0.25@reset=mix"].reset == "mix"
    assert set(diff(cfgs["guitar"], cfgs["guitar@alpha=0.25@reset=mix"])) == {"alpha", "reset"}
    with pytest.raises(ConfigError, match="may set only alpha, reset, reset_mode.*--set"):
        compare.parse_algos("guitar@num_envs=8")
    with pytest.raises(ConfigError, match="bc trains no learner"):
        compare.parse_algos("guitar,bc@alpha=0.5")
    with pytest.raises(ConfigError, match="ALGO@KEY=VALUE"):
        compare.parse_algos("guitar@alpha")
    with pytest.raises(ConfigError, match="unknown algorithm.*gutar@alpha=0.2"):
        compare.parse_algos("gutar@alpha=0.2")
    with pytest.raises(ConfigError, match="alpha must lie in"):
        compare.configs_for(["guitar@alpha=2"], "pointmass", "cpu", {})


def test_algorithms_whose_configs_differ_beyond_their_resets_are_refused():
    """pointmass's algorithms differ only in their reset distribution and share one program; a
    second learner config with another env batch cannot, and the error names the key."""
    import dataclasses

    cfgs = compare.configs_for(["guitar", "mm", "bc"], "pointmass", "cpu", {})
    assert {c.algo for c in cfgs.values()} == {"guitar", "mm", "bc"}
    assert len({(c.num_envs, c.total_env_steps, c.seed) for c in cfgs.values()}) == 1
    cfgs["mm"] = dataclasses.replace(cfgs["mm"], num_envs=32)
    with pytest.raises(ConfigError, match="differ in num_envs"):
        compare.check_sweepable(cfgs)


def test_iqm_interval_is_rliables():
    """IQM of 5 seeds = mean of the middle 3 (scipy's trim_mean 0.25, as rliable); the interval holds it."""
    point, lo, hi = iqm_interval([1.0, 2.0, 3.0, 4.0, 100.0])
    assert point == pytest.approx(3.0) and lo <= point <= hi and hi < 100.0


def test_iqm_curve_is_rliables_per_point_and_reproducible():
    """iqm_curve's one vectorised trimmed mean gives rliable's own per-point IQM and intervals
    (the same bootstrap draws: rliable's aggregate_iqm applied column by column); the same seed
    gives the same interval (rliable 1.2 resamples from numpy's global RNG, whatever random_state
    it is given), and the caller's global RNG is left as it was."""
    from rliable import library as rly
    from rliable import metrics

    from guitar_jax.stats import iqm_curve

    scores = np.random.RandomState(1).normal(100.0, 30.0, size=(5, 7))
    before = np.random.get_state()[1].copy()
    point, lo, hi = iqm_curve(scores, reps=500, seed=3)
    assert np.array_equal(np.random.get_state()[1], before)
    again = iqm_curve(scores, reps=500, seed=3)
    np.testing.assert_array_equal(np.stack([point, lo, hi]), np.stack(again))
    by_column = lambda x: np.array([metrics.aggregate_iqm(x[:, j]) for j in range(x.shape[1])])
    np.random.seed(3)
    want, interval = rly.get_interval_estimates({"run": scores}, by_column, reps=500)
    np.testing.assert_allclose(point, want["run"], rtol=1e-12)
    np.testing.assert_allclose(lo, interval["run"][0], rtol=1e-12)
    np.testing.assert_allclose(hi, interval["run"][1], rtol=1e-12)


def test_steps_to_90_percent_of_pi_star_reads_the_iqm_curve():
    """random 0, pi* 100: the target is 90. IQM of 5 seeds = mean of the middle 3: at the second
    evaluation (80, 90, 95, 99, 0) it is 88.3 (not yet), at the third (89, 90, 91, 0, 200) 90.0."""
    steps, walls = [10, 20, 30], [60.0, 120.0, 180.0]
    returns = [[0, 0, 0, 0, 0], [80, 90, 95, 99, 0], [89, 90, 91, 0, 200]]
    refs = {"pi*": 100.0, "random": 0.0, "expert": 120.0}
    assert compare.to_fraction_of_pi_star(steps, returns, walls, refs) == {"env_steps": 30, "wall_s": 180.0}
    assert compare.to_fraction_of_pi_star(steps, returns, walls, {**refs, "pi*": 200.0}) is None
    assert compare.to_fraction_of_pi_star(steps, returns, walls, {**refs, "pi*": -1.0}) is None  # pi* below random
    table = compare.summary_table({
        "env": "pointmass", "preset": "cpu", "seeds": 5, "env_steps": 30, "finished": True, "devices": ["cpu"],
        "wall_clock_s": 200.0, "not_applicable": {"filter": "cannot be reset into another body: ..."}, "references": refs,
        "algorithms": {"guitar": {"iqm": 90.0, "iqm_ci95": [80.0, 95.0], "mean": 76.0, "se": 30.0,
                                  "returns": returns[2], "to_90pct_pi_star": {"env_steps": 30, "wall_s": 180.0}},
                       "mm": {"iqm": 10.0, "iqm_ci95": [0.0, 20.0], "mean": 10.0, "se": 5.0, "returns": [10] * 5,
                              "to_90pct_pi_star": None}}})
    rows = {line.split("|")[1].strip(): line.count("|") for line in table.splitlines() if line.startswith("| ")}
    assert len(set(rows.values())) == 1  # every row has the header's columns
    assert "| 30 | 3.0 min |" in table and "| not reached |" in table and "3.3 min on cpu" in table
    assert "| 90.0 [80.0, 95.0] | 76.0 +- 30.0 | 89, 90, 91, 0, 200 |" in table  # returns of 100s: whole seeds


def test_summary_table_keeps_the_decimals_of_a_small_scale():
    """The time maze scores metres (0-4): whole numbers would print its seeds as "3, 3, 3"."""
    table = compare.summary_table({
        "env": "antmaze_time", "preset": "paper", "seeds": 3, "env_steps": 0, "finished": True, "devices": ["cpu"],
        "wall_clock_s": 60.0, "not_applicable": {}, "references": {"random": 0.09, "expert": 2.93, "pi*": 2.5},
        "algorithms": {"bc": {"iqm": 2.951, "iqm_ci95": [2.76, 3.17], "mean": 2.95, "se": 0.08,
                              "returns": [3.2, 3.12, 2.89], "to_90pct_pi_star": None}}})
    assert "| bc | 2.95 [2.76, 3.17] | 2.95 +- 0.08 | 3.20, 3.12, 2.89 | offline |" in table
    assert "random 0.09, expert 2.93, pi* 2.50" in table


def test_physics_resets_are_counted_from_the_logged_fractions(tmp_path):
    """Each row's fraction is a mean over its period's env steps and seeds: 0.01 of 100 steps x 2
    seeds, then 0.005 of the next 300, is 2 + 3 = 5 steps undone; a folder of older rows has none."""
    for algo, rows in {"mm": [(100, 0.01), (400, 0.005)], "guitar": [(100, 0.0), (400, 0.0)]}.items():
        (tmp_path / algo).mkdir()
        (tmp_path / algo / "metrics.jsonl").write_text("".join(
            json.dumps({"train/env_steps": s, "train/physics_reset_fraction": f}) + "\n" for s, f in rows))
    (tmp_path / "filter").mkdir()
    (tmp_path / "filter" / "metrics.jsonl").write_text(json.dumps({"train/env_steps": 100}) + "\n")
    assert compare._physics_resets(tmp_path, ["mm", "guitar", "filter"], seeds=2) == {"mm": 5, "guitar": 0}
    table = compare.summary_table({
        "env": "pointmass", "preset": "cpu", "seeds": 2, "env_steps": 400, "finished": True, "devices": ["cpu"],
        "wall_clock_s": 60.0, "not_applicable": {}, "references": {"random": 0.0}, "algorithms": {},
        "physics_resets": {"mm": 5, "guitar": 0}})
    assert "Physics guard (a blown-up step undone, its episode ended): mm 5, guitar 0 env steps." in table


def test_a_resumed_comparison_keeps_its_bc_baselines(tmp_path, monkeypatch, caplog):
    """A BC baseline's folder holding run_bc's row (an earlier call of the run) is kept, not
    retrained; an absent or empty metrics.jsonl is trained, through run_bc, into that folder."""
    cfg = compare.configs_for(["bc"], "pointmass", "cpu", {})["bc"]
    trained = []

    def fake_run_bc(cfg, exp, run_log, key):
        trained.append(run_log.path)
        row = {"train/env_steps": 0, "eval/return": 2.0, "eval/returns": [1.0, 3.0]}
        run_log.write(row)
        return row

    monkeypatch.setattr(compare, "run_bc", fake_run_bc)
    folder = tmp_path / "bc"
    assert compare.bc_returns(cfg, None, folder, None) == [1.0, 3.0]  # absent: trained
    assert trained == [folder / "metrics.jsonl"]
    (folder / "metrics.jsonl").write_text(json.dumps({"train/env_steps": 0, "eval/returns": [5.0, 7.0]}) + "\n")
    caplog.set_level(logging.INFO, logger="guitar_jax.run")
    assert compare.bc_returns(cfg, None, folder, None) == [5.0, 7.0] and len(trained) == 1  # kept
    assert "bc: kept from an earlier call" in caplog.text
    (folder / "metrics.jsonl").write_text("\n")
    assert compare.bc_returns(cfg, None, folder, None) == [1.0, 3.0] and len(trained) == 2  # empty: trained
    assert len((folder / "metrics.jsonl").read_text().splitlines()) == 1


@pytest.mark.slow
def test_comparison_run_matches_runs_alone_and_writes_one_table(tmp_path, monkeypatch, capsys):
    """mm,guitar@alpha=0.25,bc on pointmass, 2 seeds, stopped by --time-budget and resumed: one
    program for mm and the GUITAR variant; the variant member's evaluation returns equal those of
    `--algo guitar --set alpha=0.25` alone (same keys; within the float32 drift of vmapping 4
    learners instead of 2, tests/test_sweep.py), the folder holds per-algorithm metrics, curves and
    a summary table with every algorithm."""
    monkeypatch.setattr(run_lib, "prefer_eigen_dots", lambda: None)  # keep this process's XLA flags
    variant = "guitar@alpha=0.25"
    # Stopped by its time budget after the first evaluation, then resumed from its checkpoint.
    assert run_lib.main(CLI + ["--algo", f"mm,{variant},bc", "--out", str(tmp_path / "cmp"), "--time-budget", "1e-6"]) == 0
    run_dir = next((tmp_path / "cmp").iterdir())
    assert json.loads((run_dir / "summary.json").read_text())["stopped_by"] == "time_budget"
    assert len((run_dir / "mm" / "metrics.jsonl").read_text().splitlines()) == 1
    assert run_lib.main(["--resume", str(run_dir), "--no-progress"]) == 0
    for name in ("comparison.json", "references.json", "curves.png", "summary.json", "summary.md",
                 "mm/metrics.jsonl", f"{variant}/metrics.jsonl", "bc/metrics.jsonl", "mm/policies/seed1.msgpack",
                 f"{variant}/policies/seed0.msgpack"):
        assert (run_dir / name).is_file(), name
    summary = json.loads((run_dir / "summary.json").read_text())
    assert set(summary["algorithms"]) == {"mm", variant, "bc"} and summary["finished"]
    assert summary["physics_resets"] == {"mm": 0, variant: 0}  # pointmass never blows up
    table = (run_dir / "summary.md").read_text()
    assert all(f"| {a} |" in table for a in ("mm", variant, "bc"))
    rows = [json.loads(line) for line in (run_dir / variant / "metrics.jsonl").read_text().splitlines()]
    swept = [row["eval/returns"] for row in rows]
    assert rows[0]["time/wall_s"] < rows[1]["time/wall_s"] <= summary["wall_clock_s"]  # counts both calls

    assert run_lib.main(CLI + ["--algo", "guitar", "--set", "alpha=0.25", "--out", str(tmp_path / "alone")]) == 0
    alone_dir = next((tmp_path / "alone").iterdir())
    alone = [json.loads(line)["eval/returns"] for line in (alone_dir / "metrics.jsonl").read_text().splitlines()]
    assert len(swept) == len(alone) == 2
    scale = max(1.0, float(np.max(np.abs(alone))))
    np.testing.assert_allclose(swept, alone, rtol=0, atol=0.02 * scale)


@pytest.mark.slow
def test_a_comparison_that_diverges_keeps_the_periods_before_and_names_the_learner(tmp_path, monkeypatch, capsys):
    """A NaN in one member's metrics in the second period (injected) ends the run with exit status 2
    and an error naming the quantity and the member; the first period's rows, curves and table stay
    (summary.json: stopped_by "non_finite", the error). The programs are the comparison test's."""
    monkeypatch.setattr(run_lib, "prefer_eigen_dots", lambda: None)
    real = compare.check_finite

    def nan_in_second_period(metrics, params, first_iteration, ckpt_dir, members):
        if first_iteration > 0:
            metrics = {**metrics, "disc/learner_f": np.asarray(metrics["disc/learner_f"]).copy()}
            metrics["disc/learner_f"][0, 3] = np.nan  # member 3: the variant's seed 1
        return real(metrics, params, first_iteration, ckpt_dir, members)

    monkeypatch.setattr(compare, "check_finite", nan_in_second_period)
    variant = "guitar@alpha=0.25"
    assert run_lib.main(CLI + ["--algo", f"mm,{variant}", "--out", str(tmp_path)]) == 2
    assert f"disc/learner_f of {variant} seed 1 became non-finite" in capsys.readouterr().err
    run_dir = next(tmp_path.iterdir())
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["stopped_by"] == "non_finite" and not summary["finished"] and summary["env_steps"] == 20_480
    assert f"{variant} seed 1" in summary["error"] and set(summary["algorithms"]) == {"mm", variant}
    assert "Stopped early: disc/learner_f" in (run_dir / "summary.md").read_text()
    assert (run_dir / "curves.png").is_file()
    assert len((run_dir / variant / "metrics.jsonl").read_text().splitlines()) == 1
    # The same summary from the folder's files alone (a run killed before writing it).
    for name in ("summary.json", "summary.md", "curves.png"):
        (run_dir / name).unlink()
    again = compare.summarise_folder(run_dir, "non_finite", summary["error"], summary["devices"])
    assert (run_dir / "curves.png").is_file() and (run_dir / "summary.md").is_file()
    assert {k: v for k, v in again.items() if k != "wall_clock_s"} == {k: v for k, v in summary.items() if k != "wall_clock_s"}


@pytest.mark.slow
def test_a_figure_stops_on_its_budget_and_the_same_command_finishes_it(tmp_path, monkeypatch):
    """A figure on pointmass: the first call's budget (spent before it starts) still runs one
    evaluation period, as run.py's, then stops with a checkpoint; the same call again resumes and
    finishes it and writes the figure's table; a third keeps the finished setting, not rerun."""
    monkeypatch.setattr(run_lib, "prefer_eigen_dots", lambda: None)
    # The comparison test's sizes: in this file (one worker), its programs come from the compile cache.
    small = {**SETS, "total_env_steps": 40_960}
    figure = experiments.Figure(name="tiny", description="a test figure", settings=("pointmass",),
                                algos=("mm", "guitar", "bc"), preset="cpu", seeds=2, set=small)
    first = experiments.run(figure, tmp_path, time_budget=1e-6, progress=False, video_steps=4)
    assert first["pointmass"]["stopped_by"] == "time_budget" and not first["pointmass"]["finished"]
    folder = tmp_path / "tiny" / "pointmass"
    assert len((folder / "mm" / "metrics.jsonl").read_text().splitlines()) == 1
    second = experiments.run(figure, tmp_path, progress=False, video_steps=4)
    assert second["pointmass"]["finished"]
    rows = (folder / "guitar" / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(r)["train/env_steps"] for r in rows] == [20_480, 40_960]
    table = (tmp_path / "tiny" / "summary.md").read_text()
    assert "## pointmass" in table and "| guitar |" in table and "| bc |" in table
    third = experiments.run(figure, tmp_path, progress=False)  # finished settings are kept, not rerun
    assert third["pointmass"]["wall_clock_s"] == second["pointmass"]["wall_clock_s"]
    # The finished setting's video: GUITAR's learner beside the expert and pi*, where OpenGL is.
    try:
        render.check_gl()
    except render.RenderError:
        assert not list(folder.glob("*-video.mp4"))
        return
    assert [p.name for p in folder.glob("*-video.mp4")] == ["guitar-video.mp4"]
