"""The figures' commands (guitar_jax/experiments.py, configs/experiments/*.toml). The end-to-end
run of a figure is in test_compare.py, beside the comparison run whose compiled programs it reuses."""

import pytest

from guitar_jax import compare, experiments
from guitar_jax.config import ConfigError

# The figures: setting lists, algorithms, preset and seeds (the paper's protocol).
EXPECTED = {
    "dynamics": (("ant_long_legs", "humanoid_long_thigh"), "paper", 5),
    "block": (("antmaze_block",), "paper", 10),
    "time": (("antmaze_time",), "paper", 5),
    "no_model": (("ant", "humanoid", "hopper"), "paper", 5),
    "dynamics_gpu": (("ant_long_legs", "humanoid_long_thigh"), "gpu", 3),
}
# Ablations beside them: their settings, members, preset and seeds.
ABLATIONS = {
    "dynamics_alpha": (("humanoid_long_thigh",), ("guitar", "guitar@alpha=0.25", "guitar@alpha=0.1", "mm"), "paper", 5),
    "block_terminations": (("antmaze_block",), ("guitar", "filter", "mm"), "paper", 10),
    "no_model_rollin_mode": (("ant",), ("guitar", "guitar@rollin_actions=mode", "filter", "mm"), "paper", 5),
}


def test_every_figure_resolves_to_one_program_per_setting():
    """Each figure's settings load at its preset, the IRL algorithms of a setting can share one
    sweep program (compare.check_sweepable), and the seeds are the figure's."""
    assert experiments.names() == sorted({**EXPECTED, **ABLATIONS})
    for name, (settings, preset, seeds) in EXPECTED.items():
        figure = experiments.load(name)
        assert (figure.settings, figure.preset, figure.seeds) == (settings, preset, seeds), name
        assert {"guitar", "mm", "bc", "bc_mix"} <= set(figure.algos)
        for setting in figure.settings:
            cfgs = experiments.configs(figure, setting)
            assert set(cfgs) == set(figure.algos)
            assert all(c.seeds == seeds and c.preset == preset and c.env == setting for c in cfgs.values())
    assert experiments.load("dynamics_gpu").departure  # the gpu scale is labelled a departure


def test_an_ablation_is_one_program_of_variants():
    """dynamics_alpha: GUITAR at three alphas beside MM in one program; block_terminations: the block
    maze's three IRL algorithms with fixed-horizon learner episodes, its resets the figure's;
    no_model_rollin_mode: the no-generative-model figure on ant beside GUITAR rolling in by the BC
    policy's mode.
    Each labels its departure."""
    for name, (settings, algos, preset, seeds) in ABLATIONS.items():
        figure = experiments.load(name)
        assert (figure.settings, figure.algos, figure.preset, figure.seeds) == (settings, algos, preset, seeds)
        assert figure.departure
        for setting in settings:
            cfgs = experiments.configs(figure, setting)
            compare.check_sweepable(cfgs)
            assert cfgs["mm"].reset == "start"
            if name == "dynamics_alpha":
                assert [cfgs[a].alpha for a in algos[:3]] == [0.5, 0.25, 0.1]
                assert all(c.num_envs == 16 and c.sac.train_freq == 4 and c.reward_shift == "learner_max"
                           for c in cfgs.values())
            elif name == "block_terminations":
                figure_cfgs = experiments.configs(experiments.load("block"), setting)
                assert all(not c.learner_terminations for c in cfgs.values())
                assert [cfgs[a].reset for a in algos] == [figure_cfgs[a].reset for a in algos]
            else:  # no_model_rollin_mode: the no_model figure's members, and GUITAR by its mode
                figure_cfgs = experiments.configs(experiments.load("no_model"), setting)
                assert all(c.reset_mode == "bc_rollin" for c in cfgs.values())
                assert [c.rollin_actions for c in cfgs.values()] == ["sample", "mode", "sample", "sample"]
                assert [cfgs[a].reset for a in algos] == [figure_cfgs[a.split("@")[0]].reset for a in algos]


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


def test_the_figure_command_shows_the_main_jobs_stage_lines(capsys):
    """The figure command's stage lines (a setting resumed, kept, out of time) reach stderr, as the
    main job's do; a plain logging.basicConfig would not (an import's warning configured the root
    logger at WARNING first)."""
    assert experiments.main(["--list"]) == 0
    capsys.readouterr()
    experiments.log.info("block: antmaze_block is finished; kept")
    assert "block: antmaze_block is finished; kept" in capsys.readouterr().err
