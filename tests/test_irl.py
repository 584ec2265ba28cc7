"""End-to-end IRL on the pointmass task: learning, resume == uninterrupted, the README example."""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import guitar_jax as gj
from guitar_jax import checkpoint
from guitar_jax import run as run_lib
from guitar_jax.config import ConfigError, load_config
from guitar_jax.evaluate import make_evaluator
from guitar_jax.irl.loop import auto_reset_mode
from guitar_jax.policy import load_policy

from cli_helpers import read_scalars

# A small IRL problem: PPO on 64 pointmass envs, a discriminator update every 10k env steps.
SMALL = {"num_envs": 64, "disc_every": 10_240, "eval_every": 20_480, "eval_episodes": 16,
         "disc.batch_size": 512, "bc.steps": 500}


def small_config(algo="guitar", steps=200_000, **extra):
    return load_config(algo, "pointmass", "cpu", {**SMALL, "total_env_steps": steps, **extra})


@pytest.fixture(scope="session")
def pointmass_data():
    from guitar_jax.data import get_dataset

    return get_dataset("pointmass_expert"), get_dataset("pointmass_offline")


@pytest.fixture(scope="session")
def references(pointmass_data):
    """Ground-truth returns of the shipped expert and of a random policy (32 episodes each)."""
    env = gj.make_env("pointmass")
    expert = gj.data.load_named_policy("pointmass")
    k = jax.random.key(7)
    return {"expert": float(make_evaluator(env, expert.network, 32)(expert.params, k)["eval/return"]),
            "random": float(make_evaluator(env, None, 32)(None, k)["eval/return"])}


@pytest.mark.slow
def test_guitar_learns_pointmass_past_threshold(pointmass_data, references):
    """GUITAR (PPO, offline resets) from 100 expert episodes: more than 70% of the way from random
    to expert in ground-truth return after 200k env steps (the reward is never seen).

    One seed. With f on the velocity and goal offset (configs/envs.toml, [pointmass.disc]) seeds 0-5
    vmapped (benchmarks/seed_spread.py, 2026-12-14) gave -19.2, -22.0, -28.4, -22.4, -27.4, -54.5
    against the threshold -56.7; with the absolute position in f's view three of six ran away."""
    expert, offline = pointmass_data
    env = gj.make_env("pointmass")
    cfg = small_config("guitar")
    algo = gj.irl.make(cfg, env, expert, gj.resets.from_dataset(offline, env))
    state = algo.init(jax.random.key(0))
    run = jax.jit(lambda s: jax.lax.scan(lambda c, _: algo.step(c), s, None, length=algo.iterations))
    state, metrics = run(state)
    assert int(state.env_steps) == algo.iterations * algo.env_steps_per_iteration
    assert np.all(np.isfinite(np.asarray(metrics["disc/loss"])))
    ret = float(make_evaluator(env, algo.network, 32)(algo.policy(state), jax.random.key(1))["eval/return"])
    threshold = references["random"] + 0.7 * (references["expert"] - references["random"])
    assert ret > threshold, (ret, references)


def readme_example() -> str:
    """The Python block of the README's "Library use" section."""
    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = text[text.index("## Library use"):]
    return section[section.index("```python") + len("```python"):section.index("```", section.index("```python") + 9)]


@pytest.mark.slow
def test_readme_library_example_vmaps_over_seeds(pointmass_data):
    """The README's library example runs as written, and a seed's outer iteration under its
    jit(vmap(step)) is bit for bit the same whichever seeds share the batch: nothing leaks across
    the seed axis. (That a vmapped solver step equals separate runs is tested per solver, in
    test_sac.py and test_ppo.py; comparing here with an unbatched IRL step cost a second ~40 s compile.)"""
    ns = {}
    exec(compile(readme_example(), "README.md", "exec"), ns)
    algo, step, states, metrics = ns["algo"], ns["step"], ns["states"], ns["metrics"]
    assert metrics["disc/loss"].shape == (4,)
    keys = jax.random.split(jax.random.key(0), 4)
    neighbours = jnp.concatenate([keys[:1], jax.random.split(jax.random.key(1), 3)])
    again, again_metrics = step(jax.vmap(algo.init)(neighbours))  # the same compiled step
    for a, b in zip(jax.tree.leaves(states), jax.tree.leaves(again)):
        np.testing.assert_array_equal(np.asarray(checkpoint._raw(a))[0], np.asarray(checkpoint._raw(b))[0])
    for name in metrics:
        np.testing.assert_array_equal(np.asarray(metrics[name])[0], np.asarray(again_metrics[name])[0])
    # The neighbours did change, and seeds differ from one another.
    assert float(metrics["disc/loss"][1]) != float(again_metrics["disc/loss"][1])
    assert abs(float(metrics["disc/loss"][0] - metrics["disc/loss"][1])) > 1e-3


def _metrics(run_dir):
    return [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


def test_a_run_shorter_than_eval_every_runs_its_own_length(pointmass_data):
    # --steps 20480 with eval_every 100,000: one period of 2 iterations (20,480 env steps), where the
    # period used to round up to eval_every's 10 iterations, 5x the steps asked for.
    cfg = small_config("mm", steps=20_480, eval_every=100_000)
    _, algo, _, _, _, per_eval = run_lib._program(cfg)
    assert algo.env_steps_per_iteration == 10_240 and algo.iterations == 2
    assert per_eval == 2


def test_resume_with_another_config_says_what_differs(tmp_path):
    cfg = small_config("mm")
    (tmp_path / "config.json").write_text(cfg.to_json())
    with pytest.raises(ConfigError, match=r"alpha: 0.0 -> 0.3"):
        run_lib.resolve(run_lib.parse_args(["--resume", str(tmp_path), "--set", "alpha=0.3"]))
    with pytest.raises(ConfigError, match=r"algo: 'mm' -> 'guitar'"):
        run_lib.resolve(run_lib.parse_args(["--resume", str(tmp_path), "--algo", "guitar"]))


def test_new_run_folder_never_overwrites(tmp_path):
    cfg = small_config()
    first = run_lib.new_run_dir(tmp_path, cfg)
    (first / "keep.txt").write_text("x")
    second = run_lib.new_run_dir(tmp_path, cfg)
    assert second != first and (first / "keep.txt").read_text() == "x"


@pytest.mark.parametrize("argv, message", [
    (["--algo", "gail"], "valid values: guitar, filter, mm, bc, bc_mix"),
    (["--preset", "tpu"], "cpu"),
    (["--set", "sac.batchsize=3"], "sac.batch_size"),
    (["--set", "alpha=1.5"], "alpha must lie in [0, 1]"),
    (["--set", "num_envs=0"], "num_envs must be > 0"),
    (["--env", "antt"], "ant_long_legs"),
])
def test_bad_cli_input_names_the_problem(argv, message, capsys, tmp_path):
    assert run_lib.main(argv + ["--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing written


def test_filter_on_another_body_is_refused():
    from guitar_jax.experiment import build_resets

    class Meta:
        env, fingerprint = "ant", "0000"

    class Fake:
        meta = Meta()

    cfg = load_config("filter", "ant_long_legs", "cpu")
    with pytest.raises(ConfigError, match="cannot be reset into another body"):
        build_resets(cfg, gj.make_env("ant_long_legs"), Fake(), None, jax.random.key(0))


@pytest.mark.slow
def test_paper_preset_sac_runs_through_its_warm_up(tmp_path, pointmass_data):
    """The paper preset's SAC (with gSDE) end to end, scaled down: its first outer iteration ends
    before learning_starts, when SAC's update metrics are NaN placeholders; the run must go on
    (it stopped there with a false NaN error), learn and finish."""
    small = {"num_envs": 4, "disc_every": 1_024, "eval_every": 2_048, "eval_episodes": 4, "total_env_steps": 6_144,
             "disc.batch_size": 256, "bc.steps": 500, "sac.buffer_size": 8_192, "sac.batch_size": 64,
             "sac.train_freq": 4, "sac.grad_steps": 16, "sac.learning_starts": 2_560, "sac.hidden": [32, 32]}
    cfg = load_config("guitar", "pointmass", "paper", small)
    assert cfg.solver == "sac" and cfg.sac.gsde
    (tmp_path / "config.json").write_text(cfg.to_json())
    summary = run_lib.train(cfg, tmp_path, progress=False, logger="tensorboard")
    assert summary["finished"]
    rows = _metrics(tmp_path)
    assert len(rows) == 3
    # --logger tensorboard: the events hold each evaluation's return at its env step.
    scalars = read_scalars(tmp_path / "tensorboard")
    for row in rows:
        assert scalars[("eval/return", row["train/env_steps"])] == pytest.approx(row["eval/return"], rel=1e-6)
    assert not np.isfinite(rows[0]["train/critic_loss"])  # the first evaluation comes before learning_starts
    assert all(np.isfinite(r["train/critic_loss"]) and r["train/grad_steps"] > 0 for r in rows[1:])
    # The run folder holds the last evaluation's learner (python -m guitar_jax.render reads it): the
    # same policy, evaluated with that evaluation's key, gives the logged return.
    network, params, meta = load_policy(tmp_path / "policies" / "seed0.msgpack")
    assert meta["env_steps"] == rows[-1]["train/env_steps"] and meta["algo"] == "guitar"
    k_eval = jax.random.split(jax.random.key(cfg.seed), 4)[3]
    key = jax.random.split(jax.random.fold_in(k_eval, len(rows) - 1), cfg.seeds)[0]
    env = run_lib._program(cfg)[0].env
    ret = make_evaluator(env, network, cfg.eval_episodes)(params, key)["eval/return"]
    assert float(ret) == pytest.approx(rows[-1]["eval/returns"][0], rel=1e-5)


@pytest.mark.slow
def test_td3bc_solver_runs_the_irl_loop(pointmass_data):
    """solver=td3bc (the paper's maze optimiser) in the IRL loop: two outer iterations on reward -f
    take TD3+BC gradient steps (after learning_starts) and stay finite; vmapped over two seeds."""
    expert, offline = pointmass_data
    env = gj.make_env("pointmass")
    cfg = small_config(solver="td3bc", num_envs=16, disc_every=1_024, steps=2_048, **{
        "td3bc.train_freq": 4, "td3bc.grad_steps": 16, "td3bc.learning_starts": 512, "td3bc.batch_size": 64,
        "td3bc.hidden": [32, 32], "td3bc.buffer_size": 4_096, "disc.batch_size": 256})
    algo = gj.irl.make(cfg, env, expert, gj.resets.from_dataset(offline, env))
    assert algo.env_steps_per_iteration == 1_024 and algo.iterations == 2
    two = lambda s: jax.lax.scan(lambda c, _: algo.step(c), s, None, length=2)
    states, metrics = jax.jit(jax.vmap(two))(jax.vmap(algo.init)(jax.random.split(jax.random.key(0), 2)))
    assert np.all(np.asarray(states.env_steps) == 2_048)
    assert np.all(np.asarray(metrics["train/grad_steps"])[:, -1] > 0)
    assert np.all(np.isfinite(np.asarray(metrics["train/critic_loss"])[:, -1]))
    assert np.all(np.isfinite(np.asarray(metrics["disc/loss"])))


@pytest.mark.slow
def test_ppo_learner_samples_can_ride_in_the_rollout(pointmass_data):
    """learner_source="rollout": the discriminator's learner samples are the PPO batch's last L
    envs (start resets only): L = ceil(4 episodes x H=100 / samples per env per iteration), at most
    num_envs / 32, else make says which sizes to change. Two iterations run and stay finite."""
    expert, offline = pointmass_data
    env = gj.make_env("pointmass")
    with pytest.raises(ValueError, match=r"needs 3 learner envs .* 400 samples .* num_envs / 32 = 2"):
        gj.irl.make(small_config(learner_source="rollout"), env, expert, gj.resets.from_dataset(offline, env))
    cfg = small_config(learner_source="rollout", disc_every=20_480, steps=40_960)
    algo = gj.irl.make(cfg, env, expert, gj.resets.from_dataset(offline, env))
    state, metrics = jax.jit(lambda s: jax.lax.scan(lambda c, _: algo.step(c), s, None, length=2))(algo.init(jax.random.key(0)))
    assert int(state.env_steps) == 2 * algo.env_steps_per_iteration == 40_960
    assert not any(k.startswith("tail/") for k in metrics)  # the samples are an output, not metrics
    assert np.all(np.isfinite(np.asarray(metrics["disc/loss"])))
    with pytest.raises(ConfigError, match="learner_source 'rollout' needs solver 'ppo'"):
        small_config(learner_source="rollout", solver="sac")


@pytest.mark.slow
def test_reward_shift_pays_every_learner_sample_at_least_zero(pointmass_data):
    """reward_shift="learner_max": after an iteration the solver's reward params are (f, c) with
    c = max f over that iteration's learner samples (re-drawn here from the same key), so
    r = c - f >= 0 on every one of them, and the reward function is exactly c - f."""
    from guitar_jax.irl import discriminator as disc_lib

    expert, offline = pointmass_data
    env = gj.make_env("pointmass")
    cfg = small_config(reward_shift="learner_max", steps=10_240)
    algo = gj.irl.make(cfg, env, expert, gj.resets.from_dataset(offline, env))
    state = algo.init(jax.random.key(0))
    new, metrics = jax.jit(algo.step)(state)
    params, shift = new.solver.reward_params
    k_learner = jax.random.split(state.key, 5)[1]
    learner = algo.learner_rollout(algo.policy(new), k_learner)
    costs = disc_lib.cost(cfg.disc, new.disc.params, learner)
    np.testing.assert_allclose(float(shift), float(jnp.max(costs)), rtol=1e-6)
    np.testing.assert_allclose(float(metrics["disc/reward_shift"]), float(shift), rtol=1e-6)
    r = disc_lib.shifted_reward(cfg.disc, (params, shift), learner.obs, learner.action, learner.obs)
    np.testing.assert_allclose(np.asarray(r), float(shift) - np.asarray(costs), rtol=1e-5, atol=1e-6)
    assert float(jnp.min(r)) >= 0.0
    with pytest.raises(ConfigError, match="reward_shift 'max' is unknown; valid values: none, learner_max"):
        small_config(reward_shift="max")


def test_one_seed_steps_without_vmap_so_its_conds_stay_conds():
    """run.over_seeds: with one seed the step runs on the squeezed state (a lax.cond stays a cond,
    so TrainEnv's auto-reset branches run only when taken); with several it is jax.vmap, where the
    batched predicate turns the cond into a select of both branches. Same values either way."""
    def step(s):
        return {"x": jax.lax.cond(s["x"][0] > 0, lambda x: x * 2.0, lambda x: x - 1.0, s["x"]), "n": s["n"] + 1}

    states = {"x": jnp.array([[1.0, 2.0]]), "n": jnp.array([3])}
    one, vmapped = run_lib.over_seeds(step, 1), jax.vmap(step)
    for name, out in jax.device_get({"one": one(states), "vmap": vmapped(states)}).items():
        np.testing.assert_array_equal(out["x"], [[2.0, 4.0]], err_msg=name)
        np.testing.assert_array_equal(out["n"], [4], err_msg=name)
    assert "cond" in str(jax.make_jaxpr(one)(states))
    assert "cond" not in str(jax.make_jaxpr(run_lib.over_seeds(step, 2))(states))
    with pytest.raises(ConfigError, match="auto_reset"):
        small_config(auto_reset="lazy")
    # A run's config records the concrete auto-reset (its checkpoints' env-state layout): here a CPU.
    assert auto_reset_mode(small_config()) == "chunks" and auto_reset_mode(small_config(auto_reset="pool")) == "pool"
    assert auto_reset_mode(small_config(seeds=2, auto_reset="auto")) == "chunks"
    cfg, _ = run_lib.resolve(run_lib.parse_args(["--env", "pointmass", "--algo", "mm"]))
    assert cfg.auto_reset == "chunks"


@pytest.mark.slow
def test_reference_returns_use_reference_episodes(pointmass_data, monkeypatch):
    """reference_returns evaluates every reference policy over cfg.reference_episodes episodes
    (not eval_episodes): the joint evaluator it builds is asked for that many, and every reference
    the pointmass setting ships (random, expert, pi*) gets a finite return."""
    from guitar_jax import experiment

    built = []
    real = experiment.make_joint_evaluator

    def spy(env, networks, episodes):
        built.append(episodes)
        return real(env, networks, episodes)

    monkeypatch.setattr(experiment, "make_joint_evaluator", spy)
    cfg = small_config(reference_episodes=6, eval_episodes=2)
    refs = experiment.reference_returns(experiment.setup(cfg, jax.random.key(0)), jax.random.key(1), with_bc=False)
    assert built == [6]
    assert set(refs) == {"random", "expert", "pi*"} and all(np.isfinite(v) for v in refs.values()), refs
