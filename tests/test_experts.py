"""Expert training: bad input fails before anything is compiled; shipped provenance; resuming over calls."""

import json

import jax
import numpy as np
import pytest

from guitar_jax.experts import train
from guitar_jax.experts.recipes import RECIPES


def test_unknown_recipe_lists_the_valid_ones():
    with pytest.raises(KeyError, match="no expert recipe 'antt'; valid: .*ant_long_legs.*pointmass"):
        train.main(["antt"])


def test_num_envs_must_be_positive():
    with pytest.raises(ValueError, match="--num-envs must be > 0, got 0"):
        train.train("pointmass", num_envs=0)


@pytest.mark.slow
def test_check_reevaluates_a_shipped_policy_here():
    from guitar_jax.experts import check

    r = check.check("pointmass", episodes=8)
    # the shipped pointmass expert (provenance: -23.3) against the uniform random policy (-134.3 over
    # 64 episodes; -91.5 over these 8)
    assert r["env"] == "pointmass" and r["episodes"] == 8 and r["horizon"] == 100
    assert r["full_episodes"] == 1.0  # reach has no termination
    assert r["return_mean"] > -40.0 > -80.0 > r["random_return"]


def test_check_refuses_an_unknown_policy_before_compiling():
    from guitar_jax.experts import check

    with pytest.raises(FileNotFoundError, match="policy 'antt' not found.*Shipped experts: .*humanoid"):
        check.main(["antt"])


@pytest.mark.parametrize("name", ["ant", "ant_long_legs", "humanoid", "humanoid_long_thigh", "hopper"])
def test_shipped_locomotion_policy_provenance_beats_random(name):
    """The GPU-trained policies ship with a provenance record that says where they came from."""
    from guitar_jax.data import load_named_policy
    from guitar_jax.envs import make_env

    policy = load_named_policy(name)
    meta = policy.meta
    assert meta["env"] == name and meta["fingerprint"] == make_env(name).fingerprint
    assert meta["device"].startswith("gpu") and meta["env_steps"] > 50_000_000
    assert meta["eval_return"] > 20 * max(abs(meta["random_return"]), 1.0)


@pytest.mark.parametrize("name", ["ant", "humanoid", "hopper"])
def test_shipped_locomotion_experts_run_nearly_full_episodes(name):
    """The experts of the paper's Ant, Humanoid and Hopper settings (150M env steps, 2026-12-22/23):
    their GPU evaluation's mean episode length is near the 1000-step horizon (ant 962, humanoid 992,
    hopper 1000; the Ant-recipe hopper of 2026-12-22 fell after 180 steps)."""
    from guitar_jax.data import load_named_policy

    meta = load_named_policy(name).meta
    assert meta["env_steps"] >= 150_000_000 and meta["eval_episodes"] >= 64
    assert meta["eval_episode_length"] >= 950


@pytest.mark.parametrize("name", ["antmaze_umaze", "antmaze_block_expert", "antmaze_block"])
def test_shipped_maze_policies_reach_the_goal(name):
    """Their GPU evaluation (64 episodes) with sampled actions, the mode the maze settings collect with."""
    from guitar_jax.data import load_named_policy, settings
    from guitar_jax.envs import make_env

    meta = load_named_policy(name).meta
    assert meta["env"] == name and meta["fingerprint"] == make_env(name).fingerprint
    assert meta["device"].startswith("gpu") and meta["eval_episodes"] >= 64
    assert meta["eval_success_sampled"] >= 0.9 and meta["random_success"] == 0.0
    assert all(not s.deterministic for s in settings.SETTINGS.values() if s.policy == name)


@pytest.fixture(scope="module")
def resumed_pointmass(tmp_path_factory):
    """Two calls of pointmass training on one --state-dir: 10 PPO steps, then to 20 (2,560 env steps each)."""
    state_dir = tmp_path_factory.mktemp("expert_state")
    first = train.train("pointmass", env_steps=25_600, state_dir=state_dir, log=lambda m: None)
    lines = []
    second = train.train("pointmass", env_steps=51_200, state_dir=state_dir, log=lines.append)
    return state_dir, first, second, lines


@pytest.mark.slow
def test_training_resumes_from_its_state_dir(resumed_pointmass):
    _, (_, p1, prov1), (_, p2, prov2), lines = resumed_pointmass
    assert prov1["env_steps"] == 25_600 and prov1["calls"] == 1
    assert any("resumed from" in m and "25,600 env steps" in m for m in lines)
    # the second call ran only the remaining 10 PPO steps, and its record sums both calls
    assert prov2["env_steps"] == 51_200 and prov2["calls"] == 2
    assert prov2["wall_clock_s"] > prov1["wall_clock_s"]
    moved = jax.tree.map(lambda a, b: float(np.max(np.abs(np.asarray(a) - np.asarray(b)))), p1.network, p2.network)
    assert max(jax.tree.leaves(moved)) > 0  # it trained on from there


@pytest.mark.slow
def test_resume_with_nothing_left_to_do_only_evaluates(resumed_pointmass):
    state_dir, _, (_, p2, _), _ = resumed_pointmass
    _, p3, prov3 = train.train("pointmass", env_steps=51_200, state_dir=state_dir, log=lambda m: None)
    assert prov3["env_steps"] == 51_200 and prov3["calls"] == 3
    same = jax.tree.map(lambda a, b: bool(np.array_equal(a, b)), p2.network, p3.network)
    assert all(jax.tree.leaves(same))


@pytest.mark.slow
def test_resume_refuses_a_state_of_another_env_or_a_corrupt_file(resumed_pointmass, tmp_path):
    import shutil

    from guitar_jax.experts import resume

    state_dir = resumed_pointmass[0]
    blob, meta = resume.paths(state_dir, "pointmass")
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(blob, other / blob.name)
    record = json.loads(meta.read_text())
    (other / meta.name).write_text(json.dumps({**record, "fingerprint": "0" * 16}))
    with pytest.raises(ValueError, match="written for env fingerprint 0{16}.*delete the pair"):
        train.train("pointmass", env_steps=51_200, state_dir=other, log=lambda m: None)
    now = RECIPES["pointmass"].ppo.activation
    (other / meta.name).write_text(json.dumps({**record, "ppo": {**record["ppo"], "activation": "tanh"}}))
    with pytest.raises(ValueError, match=rf"other PPO settings \(activation: 'tanh' there, '{now}' now\)"):
        train.train("pointmass", env_steps=51_200, state_dir=other, log=lambda m: None)
    (other / meta.name).write_text(json.dumps(record))
    (other / blob.name).write_bytes(blob.read_bytes()[:100])
    with pytest.raises(ValueError, match="pointmass.ppo-state.msgpack: cannot resume.*delete"):
        train.train("pointmass", env_steps=51_200, state_dir=other, log=lambda m: None)


@pytest.mark.slow
def test_a_run_cut_off_mid_way_leaves_its_last_periodic_state(tmp_path):
    """save_every=0 saves after every logged chunk: a process killed later resumes from there."""
    from guitar_jax.experts import resume

    class Killed(Exception):
        pass

    seen = []

    def log(message):  # the third training chunk's line stands for the process being killed
        seen.append(message)
        if "env steps  return" in message and len(seen) == 3:
            raise Killed

    with pytest.raises(Killed):
        train.train("pointmass", env_steps=76_800, state_dir=tmp_path, log=log, save_every=0.0)
    record = json.loads(resume.paths(tmp_path, "pointmass")[1].read_text())
    assert record["env_steps"] == 51_200 and record["calls"] == 1  # 20 of 30 PPO steps, saved after the second chunk
    _, _, prov = train.train("pointmass", env_steps=76_800, state_dir=tmp_path, log=lambda m: None)
    assert prov["env_steps"] == 76_800 and prov["calls"] == 2


def test_ant_long_legs_pistar_scores_above_the_best_learner_known_on_its_body():
    """The paper's pi* is the best realizable policy: it must not be beaten by a learner on the same
    body. Best learner known on ant_long_legs: 5,246 (GUITAR, gpu preset, H100, 2026-12-22); the
    252M-step pi* it replaces scored 4,352."""
    from guitar_jax.data import load_named_policy

    meta = load_named_policy("ant_long_legs").meta
    assert meta["eval_return"] >= 5246 and meta["eval_episodes"] >= 64


def test_train_applies_and_records_ppo_overrides():
    """`--ppo KEY=VALUE` changes the recipe that trains (and so its provenance); an unknown key
    fails before any training, naming it."""
    from guitar_jax.config.load import ConfigError
    from guitar_jax.experts import train

    recipe = train.resolve_recipe("ant_long_legs", 1000, 8, {"lr_schedule": "linear", "gamma": "0.99"})
    assert (recipe.ppo.lr_schedule, recipe.ppo.gamma, recipe.env_steps, recipe.num_envs) == ("linear", 0.99, 1000, 8)
    assert train.resolve_recipe("ant_long_legs").ppo.lr_schedule == "constant"
    with pytest.raises(ConfigError, match="ppo.gama"):
        train.main(["ant_long_legs", "--ppo", "gama=0.99"])
    with pytest.raises(ValueError, match="lr_schedule"):
        train.resolve_recipe("ant_long_legs", ppo_overrides={"lr_schedule": "cosine"})
