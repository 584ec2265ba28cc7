"""The figures' commands (guitar_jax/experiments.py, configs/experiments/*.toml)."""

import json

import pytest

from guitar_jax import experiments
from guitar_jax import run as run_lib
from guitar_jax.config import ConfigError

# The figures: setting lists, algorithms, preset and seeds (the paper's protocol).
EXPECTED = {
    "dynamics": (("ant_long_legs", "humanoid_long_thigh"), "paper", 5),
    "block": (("antmaze_block",), "paper", 10),
    "time": (("antmaze_time",), "paper", 5),
    "no_model": (("ant", "humanoid", "hopper"), "paper", 5),
    "dynamics_gpu": (("ant_long_legs", "humanoid_long_thigh"), "gpu", 3),
}


def test_every_figure_resolves_to_one_program_per_setting():
    """Each figure's settings load at its preset, the IRL algorithms of a setting can share one
    sweep program (compare.check_sweepable), and the seeds are the figure's."""
    assert experiments.names() == sorted(EXPECTED)
    for name, (settings, preset, seeds) in EXPECTED.items():
        figure = experiments.load(name)
        assert (figure.settings, figure.preset, figure.seeds) == (settings, preset, seeds), name
        assert {"guitar", "mm", "bc", "bc_mix"} <= set(figure.algos)
        for setting in figure.settings:
            cfgs = experiments.configs(figure, setting)
            assert set(cfgs) == set(figure.algos)
            assert all(c.seeds == seeds and c.preset == preset and c.env == setting for c in cfgs.values())
    assert experiments.load("dynamics_gpu").departure  # the gpu scale is labelled a departure


def test_unknown_figures_and_keys_are_named(tmp_path, monkeypatch, capsys):
    with pytest.raises(ConfigError, match="no experiment 'dynamic'.*dynamics"):
        experiments.load("dynamic")
    assert experiments.main(["dynamic"]) == 2
    assert "no experiment 'dynamic'" in capsys.readouterr().err
    bad = tmp_path / "configs" / "experiments"
    bad.mkdir(parents=True)
    (bad / "x.toml").write_text('settings = ["pointmass"]\nalgos = ["mm"]\npreset = "cpu"\nseeds = 1\nseed = 3\n')
    monkeypatch.setattr(experiments, "data_dir", lambda kind: tmp_path / kind)
    with pytest.raises(ConfigError, match="unknown keys seed; missing description"):
        experiments.load("x")


@pytest.mark.slow
def test_a_figure_stops_on_its_budget_and_the_same_command_finishes_it(tmp_path, monkeypatch):
    """A figure on pointmass: the first call's budget (spent before it starts) still runs one
    evaluation period, as run.py's, then stops with a checkpoint; the same call again resumes and
    finishes it and writes the figure's table; a third keeps the finished setting, not rerun."""
    monkeypatch.setattr(run_lib, "prefer_eigen_dots", lambda: None)
    small = {"num_envs": 64, "disc_every": 10_240, "eval_every": 10_240, "total_env_steps": 20_480,
             "eval_episodes": 4, "reference_episodes": 4, "disc.batch_size": 512, "bc.steps": 500}
    figure = experiments.Figure(name="tiny", description="a test figure", settings=("pointmass",),
                                algos=("mm", "guitar", "bc"), preset="cpu", seeds=2, set=small)
    first = experiments.run(figure, tmp_path, time_budget=1e-6, progress=False)
    assert first["pointmass"]["stopped_by"] == "time_budget" and not first["pointmass"]["finished"]
    folder = tmp_path / "tiny" / "pointmass"
    assert len((folder / "mm" / "metrics.jsonl").read_text().splitlines()) == 1
    second = experiments.run(figure, tmp_path, progress=False)
    assert second["pointmass"]["finished"]
    rows = (folder / "guitar" / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(r)["train/env_steps"] for r in rows] == [10_240, 20_480]
    table = (tmp_path / "tiny" / "summary.md").read_text()
    assert "## pointmass" in table and "| guitar |" in table and "| bc |" in table
    third = experiments.run(figure, tmp_path, progress=False)  # finished settings are kept, not rerun
    assert third["pointmass"]["wall_clock_s"] == second["pointmass"]["wall_clock_s"]
