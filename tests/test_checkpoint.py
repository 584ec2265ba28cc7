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
