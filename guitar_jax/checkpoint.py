"""Orbax checkpoints of run states.

A state is stored as its flat list of leaves (PRNG keys as their raw data); zero-size leaves
(MJX keeps some, e.g. `act` of models without actuator state) are skipped, since orbax refuses
them, and come back from the template. Orbax writes into a temporary folder and renames it when
complete, so a process killed mid-save leaves no `step_*` folder that `latest` would pick (only a
`step_*.orbax-checkpoint-tmp*` folder, which the next `save` removes).
"""

import shutil
from pathlib import Path

import jax
import numpy as np
import orbax.checkpoint as ocp

_PREFIX = "step_"
_TMP = ".orbax-checkpoint-tmp"  # orbax's suffix of a save in progress


class CheckpointError(RuntimeError):
    """A checkpoint folder that cannot be read back into the run's state."""


def _is_key(x) -> bool:
    return hasattr(x, "dtype") and jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def _raw(x):
    return jax.random.key_data(x) if _is_key(x) else x


def _stored(leaves) -> dict:
    return {f"{i:05d}": np.asarray(_raw(x)) for i, x in enumerate(leaves) if np.size(_raw(x)) > 0}


def save(directory: Path, step: int, state) -> Path:
    """Writes `state` to directory/step_<step> (atomically) and returns that path.

    Orbax temporary folders left by a process killed mid-save are removed first. A failed write
    (e.g. a full disk) removes its own temporary folder and raises CheckpointError; the complete
    checkpoints already in `directory` are left as they were.
    """
    path = (Path(directory) / f"{_PREFIX}{step:09d}").resolve()
    for stale in path.parent.glob(f"{_PREFIX}*{_TMP}*"):
        shutil.rmtree(stale, ignore_errors=True)
    try:
        with ocp.StandardCheckpointer() as ckptr:
            ckptr.save(path, _stored(jax.tree.leaves(jax.device_get(state))))
            ckptr.wait_until_finished()
    except Exception as err:
        for tmp in path.parent.glob(f"{path.name}{_TMP}*"):
            shutil.rmtree(tmp, ignore_errors=True)
        last = latest(path.parent) if path.parent.is_dir() else None
        raise CheckpointError(
            f"cannot write checkpoint {path} ({type(err).__name__}: {err}); nothing of it was kept. "
            f"Last complete checkpoint: {last or 'none'}. Free disk space (or fix the folder's permissions), "
            "then resume the run from that checkpoint (python -m guitar_jax.run --resume RUN_DIR)") from err
    return path


def step_of(path: Path) -> int:
    return int(Path(path).name[len(_PREFIX):])


def latest(directory: Path) -> Path | None:
    """The newest complete checkpoint in `directory` (orbax's temporary folders are skipped)."""
    done = [p for p in Path(directory).glob(f"{_PREFIX}*") if p.is_dir() and p.name[len(_PREFIX):].isdigit()]
    return max(done, key=step_of) if done else None


def restore(path: Path, template):
    """The state saved at `path`, with the structure, dtypes and key types of `template`.

    Raises CheckpointError for a folder that is unreadable (missing, truncated or corrupt files)
    or that holds another state (other leaves, shapes or dtypes: a checkpoint of another config).
    """
    with_paths, treedef = jax.tree_util.tree_flatten_with_path(template)
    leaves = [x for _, x in with_paths]
    want = _stored(leaves)
    try:
        with ocp.StandardCheckpointer() as ckptr:
            raw = ckptr.restore(Path(path).resolve())
        raw = {k: np.asarray(v) for k, v in raw.items()}
    except Exception as err:  # orbax raises several types for missing, truncated or corrupt files
        raise CheckpointError(
            f"checkpoint {path} cannot be restored into this run's state ({type(err).__name__}: {err}); "
            f"delete that folder to resume from the one before it, or start a new run") from err
    names = {f"{i:05d}": jax.tree_util.keystr(p) for i, (p, _) in enumerate(with_paths)}
    problems = [f"{len(raw)} stored arrays there, {len(want)} here"] if set(raw) != set(want) else []
    problems += [f"{names[k]} is {raw[k].dtype}{list(raw[k].shape)} there, {v.dtype}{list(v.shape)} here"
                 for k, v in want.items() if k in raw and (raw[k].shape, raw[k].dtype) != (v.shape, v.dtype)]
    if problems:
        shown = "; ".join(problems[:3]) + (f"; and {len(problems) - 3} more" if len(problems) > 3 else "")
        raise CheckpointError(
            f"checkpoint {path} holds another state than this run's ({shown}): it was written by a run of "
            f"another config or version; resume it with the config.json it was made with, or start a new run")
    out = []
    for i, x in enumerate(leaves):
        r = raw.get(f"{i:05d}")
        if r is None:
            out.append(x)
        elif _is_key(x):
            out.append(jax.random.wrap_key_data(r, impl=jax.random.key_impl(x)))
        elif getattr(x, "weak_type", False):
            # A weakly typed leaf (a Python float in a struct, e.g. brax's normalizer std_eps) stays
            # weak: as a plain array it would make every jitted function of the state compile again.
            out.append(x.at[...].set(r))
        else:
            out.append(r)
    return jax.tree.unflatten(treedef, out)
