"""Orbax checkpoints of run states.

A state is stored as its flat list of leaves (PRNG keys as their raw data); zero-size leaves
(MJX keeps some, e.g. `act` of models without actuator state) are skipped, since orbax refuses
them, and come back from the template. Orbax writes into a temporary folder and renames it when
complete, so a process killed mid-save leaves no `step_*` folder that `latest` would pick.
"""

from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp

_PREFIX = "step_"


class CheckpointError(RuntimeError):
    """A checkpoint folder that cannot be read back into the run's state."""


def _is_key(x) -> bool:
    return hasattr(x, "dtype") and jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def _raw(x):
    return jax.random.key_data(x) if _is_key(x) else x


def _stored(leaves) -> dict:
    return {f"{i:05d}": np.asarray(_raw(x)) for i, x in enumerate(leaves) if np.size(_raw(x)) > 0}


def save(directory: Path, step: int, state) -> Path:
    """Writes `state` to directory/step_<step> (atomically) and returns that path."""
    path = (Path(directory) / f"{_PREFIX}{step:09d}").resolve()
    with ocp.StandardCheckpointer() as ckptr:
        ckptr.save(path, _stored(jax.tree.leaves(jax.device_get(state))))
        ckptr.wait_until_finished()
    return path


def step_of(path: Path) -> int:
    return int(Path(path).name[len(_PREFIX):])


def latest(directory: Path) -> Path | None:
    """The newest complete checkpoint in `directory` (orbax's temporary folders are skipped)."""
    done = [p for p in Path(directory).glob(f"{_PREFIX}*") if p.is_dir() and p.name[len(_PREFIX):].isdigit()]
    return max(done, key=step_of) if done else None


def restore(path: Path, template):
    """The state saved at `path`, with the structure, dtypes and key types of `template`."""
    leaves, treedef = jax.tree.flatten(template)
    target = {k: jax.ShapeDtypeStruct(v.shape, v.dtype) for k, v in _stored(leaves).items()}
    try:
        with ocp.StandardCheckpointer() as ckptr:
            raw = ckptr.restore(Path(path).resolve(), target)
    except Exception as err:  # orbax raises several types for missing, truncated or mismatched files
        raise CheckpointError(
            f"checkpoint {path} cannot be restored into this run's state ({type(err).__name__}: {err}); "
            f"delete that folder to resume from the one before it, or start a new run") from err
    out = []
    for i, x in enumerate(leaves):
        r = raw.get(f"{i:05d}")
        if r is None:
            out.append(x)
        elif _is_key(x):
            out.append(jax.random.wrap_key_data(np.asarray(r), impl=jax.random.key_impl(x)))
        else:
            out.append(np.asarray(r))
    return jax.tree.unflatten(treedef, out)
