"""Sweeps (irl/sweep.py): reset distributions as data, members equal to runs alone, sharding."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import guitar_jax as gj
from guitar_jax.config import load_config
from guitar_jax.envs.wrapper import TrainEnv
from guitar_jax.resets import ModelMismatchError, ResetBuffer

ROOT = Path(__file__).resolve().parents[1]
# PPO on 64 pointmass envs, one PPO call (2,560 env steps) per discriminator update, two updates.
SMALL = {"num_envs": 64, "disc_every": 2_560, "total_env_steps": 5_120, "disc.batch_size": 512}
# Tolerances. XLA:CPU compiles a batch of 4 members otherwise than a batch of 2 (other loop
# splits and vector lanes), which reassociates float32 sums: plain `irl.make` vmapped over 4 seeds
# and over 2 seeds already differ by ~1e-7 relative after one IRL iteration, and PPO's 32 Adam steps,
# the learner episodes and the discriminator update of a second carry that to at most 1e-3 of a
# metric's scale (measured: value_loss 3e-3 of 34, disc/loss 2.5e-4 of 0.3). So: the same batch
# shape is compared tightly (the sweep's GUITAR members were measured bit for bit equal to
# make's 4-seed run); across batch shapes, the first iteration tightly and the second within 1%
# of each metric's scale. A wrong reset distribution or key moves metrics by 1e-2 to 1 at once.
SAME_SHAPE = dict(rtol=1e-6, atol=1e-7)
FIRST_ITERATION = dict(rtol=1e-5, atol=1e-6)
DRIFT = 1e-2


def assert_runs_close(got: dict, want: dict, label: str, same_shape: bool) -> None:
    """Metrics [iterations] of one member against its run alone (see the tolerances above)."""
    for name in want:
        g, w = np.asarray(got[name], np.float64), np.asarray(want[name], np.float64)
        if same_shape:
            np.testing.assert_allclose(g, w, **SAME_SHAPE, err_msg=f"{name} of {label}")
            continue
        np.testing.assert_allclose(g[:1], w[:1], **FIRST_ITERATION, err_msg=f"{name} of {label}, iteration 1")
        scale = np.nanmax(np.abs(w)) if np.isfinite(w).any() else 0.0
        np.testing.assert_allclose(g, w, rtol=0, atol=DRIFT * scale + 1e-7, err_msg=f"{name} of {label}, drift")


def small_config(algo, **extra):
    return load_config(algo, "pointmass", "cpu", {**SMALL, **extra})


@pytest.fixture(scope="module")
def env():
    return gj.make_env("pointmass")


def rows(env, n, seed=0):
    rng = np.random.default_rng(seed)
    return ResetBuffer.create(env, rng.uniform(-1, 1, (n, 2)), rng.uniform(-1, 1, (n, 2)),
                              t=rng.integers(0, 99, n), goal=rng.uniform(-1, 1, (n, 2)))


def test_padded_buffer_draws_as_unpadded_and_never_its_padding(env):
    buf = rows(env, 7)
    keys = jax.random.split(jax.random.key(1), 4000)
    draw = jax.jit(jax.vmap(lambda b, k: b.sample(k)[2], in_axes=(None, 0)))
    unpadded, padded = draw(buf, keys), draw(buf.pad(32), keys)
    np.testing.assert_array_equal(unpadded, padded)  # the same rows for the same keys: single runs unchanged
    assert set(np.asarray(padded)) == set(np.asarray(buf.t))  # all 7 valid rows drawn, no padding row
    stacked = ResetBuffer.stack([buf, rows(env, 3, seed=1)])
    assert stacked.qpos.shape == (2, 7, 2) and list(stacked.n) == [7, 3]
    short = jax.tree.map(lambda x: x[1], stacked)
    np.testing.assert_array_equal(draw(short, keys), draw(rows(env, 3, seed=1), keys))
    with pytest.raises(ValueError, match="pad to >= 7"):
        buf.pad(3)
    with pytest.raises(ValueError, match="concatenate before padding"):
        buf.pad(8).concat(buf)
    with pytest.raises(ModelMismatchError, match="cannot stack"):
        ResetBuffer.stack([buf, rows(env, 3).replace(fingerprint="another model")])


def test_traced_alpha_resets_as_the_float_alpha(env):
    buf = rows(env, 7)
    key = jax.random.key(2)
    as_float = jax.jit(TrainEnv(env, 64, buf, alpha=0.5, auto_reset="chunks").reset)(key)
    as_data = jax.jit(lambda a, k: TrainEnv(env, 64, buf, alpha=a, auto_reset="chunks").reset(k))(jnp.float32(0.5), key)
    np.testing.assert_array_equal(as_float.obs, as_data.obs)
    assert 0 < np.mean(np.isin(np.asarray(as_data.info["t"]), np.asarray(buf.t)[np.asarray(buf.t) > 0])) < 1
    with pytest.raises(ValueError, match="traced alpha needs a ResetBuffer"):
        jax.jit(lambda a: TrainEnv(env, 4, None, alpha=a).num_envs)(jnp.float32(0.5))


def alone(cfg, env, expert, resets, keys, iterations):
    """The metrics [iterations, seeds] of one algorithm run as run.py runs seeds > 1: jax.vmap."""
    algo = gj.irl.make(cfg, env, expert, resets)
    step = jax.jit(jax.vmap(algo.step))
    states, out = jax.vmap(algo.init)(keys), []
    for _ in range(iterations):
        states, metrics = step(states)
        out.append(metrics)
    return jax.device_get(jax.tree.map(lambda *xs: jnp.stack(xs), *out))


def swept(cfg, env, expert, distributions, keys, iterations, devices=None):
    members = gj.irl.sweep.grid(distributions, keys)
    sweep = gj.irl.make_sweep(cfg, env, expert, members.resets, members.alphas)
    states = gj.irl.init_sharded(sweep, members.keys, devices)
    step, out = gj.irl.jit_sharded(sweep.step, devices), []
    for _ in range(iterations):
        states, metrics = step(states)
        out.append(metrics)
    # devices the members' states live on after the steps, and the step's compiles (one: its outputs
    # keep the inputs' layout, so the second call finds the first's executable)
    spread = (len(states.alpha.sharding.device_set), step._cache_size())
    return members.labels, jax.device_get(jax.tree.map(lambda *xs: jnp.stack(xs), *out)), spread


@pytest.mark.slow
def test_rollin_members_equal_their_runs_alone(env):
    """Without a generative model: GUITAR and FILTER roll in two BC policies (pools redrawn every
    iteration inside the step), GUITAR by the policy's mode and FILTER by its samples (the action
    rule is a member's data), MM rolls in none; the GUITAR and MM members give their runs alone's
    metrics (FILTER's is the GUITAR path with other params and actions: one compile fewer), and
    FILTER's other policy shows in its metrics."""
    from guitar_jax.data import get_dataset, load_named_policy

    expert = get_dataset("pointmass_expert")
    policy = load_named_policy("pointmass")
    other = jax.tree.map(lambda x: x * 0.5 if jnp.issubdtype(x.dtype, jnp.floating) else x, policy.params)
    guitar = gj.resets.Rollin(env, policy.network, policy.params, 16, actions="mode")
    filter_ = gj.resets.Rollin(env, policy.network, other, 16)
    cfg = small_config("guitar", seeds=2)
    keys = jax.random.split(jax.random.key(0), 2)
    dists = {"mm": (None, 0.0), "guitar": (guitar, cfg.alpha), "filter": (filter_, 1.0)}
    labels, got, _ = swept(cfg, env, expert, dists, keys, 2)
    for algo in ("mm", "guitar"):
        resets, alpha = dists[algo]
        want = alone(dataclasses.replace(cfg, alpha=alpha), env, expert, resets, keys, 2)
        for m, seed in ((m, seed) for m, (a, seed) in enumerate(labels) if a == algo):
            assert_runs_close({k: v[:, m] for k, v in got.items() if k in want},
                              {k: v[:, seed] for k, v in want.items()}, f"{algo} seed {seed}", False)
    fell = got["resets/rollin_fell"]
    assert np.all(np.isfinite(fell)) and got["disc/loss"].shape == (2, 6)
    # The two roll-in policies do differ in what they hand the learner.
    assert abs(got["disc/loss"][-1, 2] - got["disc/loss"][-1, 4]) > 1e-4
    with pytest.raises(ValueError, match="not both"):
        gj.irl.make_sweep(cfg, env, expert, [guitar, rows(env, 7)], [0.5, 0.5])


DEVICE_SCRIPT = """
import json, jax, numpy as np, guitar_jax as gj
jax.config.update("jax_compilation_cache_dir", {cache!r})
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
from test_sweep import alone, small_config, swept
from guitar_jax.data import get_dataset
env = gj.make_env("pointmass")
expert, offline = get_dataset("pointmass_expert"), get_dataset("pointmass_offline")
cfg = small_config("guitar", seeds=2)
dists = {{"mm": (None, 0.0), "guitar": (gj.resets.from_dataset(offline, env), cfg.alpha)}}
keys = jax.random.split(jax.random.key(0), 2)
out = {{"devices": len(jax.devices())}}
for label, devices in (("one", jax.devices()[:1]), ("two", jax.devices()[:2])):
    labels, metrics, spread = swept(cfg, env, expert, dists, keys, 2, devices)
    out[label] = {{k: np.asarray(v).tolist() for k, v in metrics.items()}}
    out[label + "_spread"] = spread
    out["labels"] = [list(m) for m in labels]
# Each algorithm alone (irl.make vmapped over seeds, as run.py runs them) in the sweep's batch
# shape: its 2 seeds repeated to 4 members.
for algo, resets in (("mm", None), ("guitar", dists["guitar"][0])):
    metrics = alone(small_config(algo, seeds=2), env, expert, resets, jax.numpy.concatenate([keys, keys]), 2)
    out["alone_" + algo] = {{k: np.asarray(v).tolist() for k, v in metrics.items()}}
# shard_sweep (device_put, one host) lays states out as init_sharded does, and refuses an uneven split.
members = gj.irl.sweep.grid(dists, keys)
sweep = gj.irl.make_sweep(cfg, env, expert, members.resets, members.alphas)
# born on one device as above (that program comes from the cache), then moved to two
moved = gj.irl.shard_sweep(gj.irl.init_sharded(sweep, members.keys, jax.devices()[:1]), jax.devices()[:2])
born = gj.irl.init_sharded(sweep, members.keys, jax.devices()[:2])
raw = lambda x: jax.random.key_data(x) if jax.numpy.issubdtype(x.dtype, jax.dtypes.prng_key) else x
out["shard_sweep_same"] = all(a.sharding == b.sharding and np.array_equal(raw(a), raw(b))
                              for a, b in zip(jax.tree.leaves(moved), jax.tree.leaves(born)))
try:
    gj.irl.shard_sweep({{"x": np.zeros(3)}}, jax.devices()[:2])
    out["uneven"] = "accepted"
except ValueError as err:
    out["uneven"] = str(err)
print("RESULT" + json.dumps(out))
"""


@pytest.mark.slow
def test_each_member_equals_its_run_alone_on_one_device_and_on_two():
    """MM + GUITAR x 2 seeds in one program. On one device each (algorithm, seed) member gives the
    metrics of the same algorithm run alone by irl.make, vmapped over seeds as run.py does, in the
    sweep's batch shape (its 2 seeds repeated to 4), to 1e-6 in both iterations. The sweep axis
    sharded over 2 (simulated CPU) devices, the jitted step unchanged, gives the one-device metrics
    within float32 reassociation. One subprocess (the device count is fixed when JAX starts) holds
    both checks, so that the one-device sweep compiles once. (Across batch shapes a member agrees
    with its run alone within float32 drift: test_rollin_members_equal_their_runs_alone.)"""
    cache = os.environ.get("GUITAR_JAX_TEST_CACHE", str(ROOT / ".jax_cache"))
    env = {**os.environ, "XLA_FLAGS": (os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2"),
           "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests")])}
    proc = subprocess.run([sys.executable, "-c", DEVICE_SCRIPT.format(cache=cache)], env=env, capture_output=True,
                          text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.split("RESULT", 1)[1])
    assert out["devices"] == 2 and out["one_spread"] == [1, 1] and out["two_spread"] == [2, 1]
    assert out["shard_sweep_same"] and "cannot be split evenly over 2 devices" in out["uneven"]
    labels = [tuple(m) for m in out["labels"]]
    assert labels == [("mm", 0), ("mm", 1), ("guitar", 0), ("guitar", 1)]
    for m, (algo, seed) in enumerate(labels):
        want = out["alone_" + algo]
        assert set(want) == set(out["one"])
        assert_runs_close({k: np.asarray(v)[:, m] for k, v in out["one"].items()},
                          {k: np.asarray(v)[:, m] for k, v in want.items()}, f"{algo} seed {seed} (4 seeds)", True)
    # The algorithms do differ (so the equality above is not that of identical runs).
    loss = np.asarray(out["one"]["disc/loss"])
    assert abs(loss[-1, 0] - loss[-1, 2]) > 1e-3
    out = {k: v for k, v in out.items() if k in ("one", "two")}
    assert set(out["one"]) == set(out["two"]) and out["one"]
    for m in range(4):  # 2 members a device against 4 on one: across batch shapes
        assert_runs_close({k: np.asarray(v)[:, m] for k, v in out["two"].items()},
                          {k: np.asarray(v)[:, m] for k, v in out["one"].items()}, f"member {m}", False)
