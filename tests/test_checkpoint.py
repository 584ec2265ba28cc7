"""The stored form of a checkpoint: few arrays per save (see guitar_jax/checkpoint.py on the
tensorstore leak this avoids), every leaf back as it was, and checkpoints of the earlier
one-array-per-leaf form still restore."""

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp

from guitar_jax import checkpoint


def many_leaves():
    """~200 small leaves of several dtypes (like a run's state), one leaf over the packing limit,
    a PRNG key, a zero-size leaf and a weakly typed scalar."""
    state = {f"w{i:03d}": jnp.full((i % 7 + 1, 3), i, jnp.float32) for i in range(190)}
    state.update({"steps": jnp.int32(7), "done": jnp.array([True, False, True]), "ids": jnp.arange(5, dtype=jnp.uint32),
                  "key": jax.random.key(3), "act": jnp.zeros((4, 0)), "std_eps": jnp.asarray(1e-6) * 1.0,
                  "buffer": jnp.arange(300 * 1000, dtype=jnp.float32).reshape(300, 1000)})  # 1.2 MB
    return state


def stored_arrays(path):
    with ocp.StandardCheckpointer() as ckptr:
        return ckptr.restore(path)


def assert_same(restored, state):
    assert jax.tree.structure(restored) == jax.tree.structure(state)
    for a, b in zip(jax.tree.leaves(restored), jax.tree.leaves(state)):
        assert checkpoint._is_key(a) == checkpoint._is_key(b)
        assert getattr(a, "weak_type", False) == getattr(b, "weak_type", False)
        a, b = np.asarray(checkpoint._raw(a)), np.asarray(checkpoint._raw(b))
        assert (a.dtype, a.shape) == (b.dtype, b.shape)
        np.testing.assert_array_equal(a, b)


def test_many_leaves_are_stored_as_few_arrays(tmp_path):
    state = many_leaves()
    path = checkpoint.save(tmp_path, 1, state)
    names = [jax.tree_util.keystr(p) for p, _ in jax.tree_util.tree_flatten_with_path(state)[0]]
    big = "%05d" % names.index("['buffer']")
    assert sorted(stored_arrays(path)) == sorted([big, "layout", "packed"])
    assert_same(checkpoint.restore(path, state), state)


def test_checkpoint_of_one_array_per_leaf_still_restores(tmp_path):
    state = many_leaves()
    old = {f"{i:05d}": np.asarray(checkpoint._raw(x)) for i, x in enumerate(jax.tree.leaves(state))
           if np.size(checkpoint._raw(x)) > 0}  # the form checkpoint.save wrote before packing
    with ocp.StandardCheckpointer() as ckptr:
        ckptr.save(tmp_path / "step_000000001", old)
    assert_same(checkpoint.restore(tmp_path / "step_000000001", state), state)


def ring_state(capacity=10, seeds=2):
    """A run-like state: a seed-batched SAC replay buffer beside a small leaf."""
    from guitar_jax.agents import replay

    buffer = jax.vmap(lambda _: replay.init(capacity, 3, 2))(jnp.arange(seeds))
    return {"replay": buffer, "steps": jnp.zeros((seeds,), jnp.int32)}


def insert_rows(state, start, n):
    """n rows of distinct values (start, start+1, ...) into every seed's buffer."""
    from guitar_jax.agents import replay
    from guitar_jax.types import Transition

    seeds = state["steps"].shape[0]
    v = jnp.arange(start, start + n, dtype=jnp.float32)
    rows = lambda *s: jnp.broadcast_to(v.reshape((n,) + (1,) * len(s)), (n,) + s)
    batch = Transition(obs=rows(3), action=rows(2), reward=v, discount=v, next_obs=rows(3) + 0.5, truncation=v)
    per_seed = jax.tree.map(lambda x: jnp.stack([x + 1000 * s for s in range(seeds)]), batch)
    return {"replay": jax.vmap(replay.insert)(state["replay"], per_seed), "steps": state["steps"] + n}


def segment_rows(directory):
    """Rows held by the replay segment files now on disk (of the reward leaf)."""
    return sum(np.load(p).shape[1] for p in (directory / "replay").glob("*-003.npy"))


def test_replay_is_saved_incrementally_and_restores_whole_across_the_ring_wrap(tmp_path):
    """Each save writes only the rows inserted since the one before (4, then 4, then 4 across the
    wrap of a 10-row ring); every checkpoint restores to exactly the state it saved; segments no
    checkpoint needs any more are deleted, and old checkpoints keep theirs."""
    state = ring_state()
    saved = {}
    for step, n in enumerate([4, 4, 4, 13], start=1):
        for k in range(0, n, 7):  # at most 7 rows per insert, as a solver step inserts a batch
            state = insert_rows(state, 100 * step + k, min(7, n - k))
        before = segment_rows(tmp_path) if (tmp_path / "replay").exists() else 0
        path = checkpoint.save(tmp_path, step, state)
        saved[path] = jax.device_get(state)
        if step <= 3:  # a full ring's worth (13 > 10 rows) is one full segment
            assert segment_rows(tmp_path) - before == n
    for path, want in saved.items():
        assert_same(checkpoint.restore(path, ring_state()), want)
    # Ring data is not in orbax's arrays: only packed small leaves and the layout.
    assert sorted(stored_arrays(path)) == ["layout", "packed"]


def test_device_and_host_states_write_the_same_replay_segments(tmp_path):
    """save slices a device buffer's new rows on the device (only they reach the host) and a host
    buffer's with numpy: both write the same segment files, across the ring's wrap too."""
    state = insert_rows(ring_state(), 0, 6)
    host = jax.device_get(state)
    assert isinstance(jax.tree.leaves(state["replay"].data)[0], jax.Array)
    assert isinstance(jax.tree.leaves(host["replay"].data)[0], np.ndarray)
    for name, s in (("device", state), ("host", host)):
        checkpoint.save(tmp_path / name, 1, s)
    state = insert_rows(state, 50, 7)  # wraps: rows 6-9, then 0-2
    for name, s in (("device", state), ("host", jax.device_get(state))):
        checkpoint.save(tmp_path / name, 2, s)
    files = sorted(p.name for p in (tmp_path / "device" / "replay").glob("*.npy"))
    assert files == sorted(p.name for p in (tmp_path / "host" / "replay").glob("*.npy"))
    assert any("-000000006-000000010-" in f for f in files) and any("-000000000-000000003-" in f for f in files)
    for f in files:
        np.testing.assert_array_equal(np.load(tmp_path / "device" / "replay" / f), np.load(tmp_path / "host" / "replay" / f))
    assert_same(checkpoint.restore(checkpoint.latest(tmp_path / "device"), ring_state()), jax.device_get(state))


def test_save_killed_after_its_segments_leaves_the_last_checkpoint_whole(tmp_path, monkeypatch):
    """A save that dies after writing its segments (orbax never commits) leaves the previous
    checkpoint restorable bit for bit, and the next save cleans up the orphans."""
    state = insert_rows(ring_state(), 0, 6)
    first = checkpoint.save(tmp_path, 1, state)
    want = jax.device_get(state)
    state = insert_rows(state, 50, 7)  # wraps: overwrites rows 6-9 and 0-2 of the 10-row ring

    def killed(*args, **kwargs):
        raise RuntimeError("killed mid-save")

    monkeypatch.setattr(ocp.StandardCheckpointer, "save", killed)
    try:
        checkpoint.save(tmp_path, 2, state)
    except checkpoint.CheckpointError:
        pass
    monkeypatch.undo()
    assert checkpoint.latest(tmp_path) == first
    assert_same(checkpoint.restore(first, ring_state()), want)
    checkpoint.save(tmp_path, 3, state)
    assert not (tmp_path / "replay" / "manifest-000000002.json").exists()
    assert_same(checkpoint.restore(checkpoint.latest(tmp_path), ring_state()), jax.device_get(state))
