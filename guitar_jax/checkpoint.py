"""Orbax checkpoints of run states.

A state is stored as its flat list of leaves (PRNG keys as their raw data); zero-size leaves
(MJX keeps some, e.g. `act` of models without actuator state) are skipped, since orbax refuses
them, and come back from the template. Leaves of up to 1 MiB are packed, as raw bytes, into one
uint8 array (`packed`), larger ones (replay buffers) are stored as arrays of their own, and a JSON
`layout` (stored as a uint8 array too) gives every leaf's dtype, shape and place. Packing keeps the
number of arrays per save small: tensorstore (0.1.84, 0.1.86 and 0.1.87 checked) leaks about 250
bytes of Python objects in every `KvStore.Spec.to_json()`, which orbax 0.12.13 calls once per array
saved (twice per array restored), so saving ~200 leaves one by one grew a process by ~0.1 MiB per
save, with a new or a shared checkpointer alike. Checkpoints
written one array per leaf (before packing) still restore.

Orbax writes into a temporary folder and renames it when complete, so a process killed mid-save
leaves no `step_*` folder that `latest` would pick (only a `step_*.orbax-checkpoint-tmp*` folder,
which the next `save` removes).

Replay buffers (`agents.replay.ReplayBuffer` nodes anywhere in the state, with or without leading
seed/sweep axes) are saved incrementally: each save writes only the ring rows inserted since the
checkpoint before it, as one `.npy` segment per data leaf under `directory/replay/`, and the
orbax checkpoint holds the buffers' `pos`/`size` plus a manifest of the segments that rebuild the
rows (later segments overwrite earlier ones). A 1M-row buffer per learner is thus written once
over a run, not once per evaluation. Segments are renamed into place before orbax commits the
checkpoint that names them, so a process killed mid-save leaves the last complete checkpoint
whole; segments no checkpoint names are removed by the next save.

Test hook: with GUITAR_JAX_TEST_SAVE_DELAY=SECONDS in the environment, every save sleeps that long
after its arrays are written into the temporary folder and before orbax commits and renames it, so
that a test can kill the process while a save is under way
(tests/test_faults.py::test_sigkill_during_a_checkpoint_save_then_resume_equals_uninterrupted).
Nothing else changes; unset or empty (the default) means no delay.
"""

import asyncio
import json
import logging
import os
import shutil
import sys
import traceback
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp

_PREFIX = "step_"
_TMP = ".orbax-checkpoint-tmp"  # orbax's suffix of a save in progress
_PACK_MAX_BYTES = 1 << 20  # leaves up to this size go into the one `packed` array
SAVE_DELAY_ENV = "GUITAR_JAX_TEST_SAVE_DELAY"  # test hook, see the module docstring


class CheckpointError(RuntimeError):
    """A checkpoint folder that cannot be read back into the run's state."""


def _is_key(x) -> bool:
    return hasattr(x, "dtype") and jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)


def _raw(x):
    return jax.random.key_data(x) if _is_key(x) else x


def _name(i: int) -> str:
    return f"{i:05d}"


def _shapes(leaves) -> dict:
    """{leaf name: (shape, dtype)} of the leaves that are stored (the non-empty ones)."""
    out = {}
    for i, x in enumerate(leaves):
        r = _raw(x)
        if np.size(r) > 0:
            out[_name(i)] = (tuple(np.shape(r)), np.dtype(r.dtype) if hasattr(r, "dtype") else np.asarray(r).dtype)
    return out


def _pack(leaves) -> dict:
    """What orbax writes for `leaves`: {"layout": JSON as uint8, "packed": uint8, "<leaf>": big leaves}."""
    layout, chunks, stored, offset = {}, [], {}, 0
    for i, x in enumerate(leaves):
        a = np.asarray(_raw(x))
        if a.size == 0:
            continue
        if a.nbytes > _PACK_MAX_BYTES:
            stored[_name(i)] = a
            layout[_name(i)] = [a.dtype.name, list(a.shape), None]
        else:
            layout[_name(i)] = [a.dtype.name, list(a.shape), offset]
            chunks.append(np.ascontiguousarray(a).reshape(-1).view(np.uint8))
            offset += a.nbytes
    if chunks:
        stored["packed"] = np.concatenate(chunks)
    stored["layout"] = np.frombuffer(json.dumps({"format": 2, "leaves": layout}).encode(), np.uint8).copy()
    return stored


def _unpack(raw: dict) -> dict:
    """{leaf name: array} from what orbax restored (either format). Raises ValueError if inconsistent."""
    if "layout" not in raw:  # one array per leaf (checkpoints written before packing)
        return raw
    layout = json.loads(raw["layout"].tobytes().decode())["leaves"]
    packed = raw.get("packed", np.zeros(0, np.uint8))
    out = {}
    for name, (dtype, shape, offset) in layout.items():
        if offset is None:
            out[name] = raw[name]
            continue
        a = np.empty(shape, jnp.dtype(dtype))
        if offset + a.nbytes > packed.size:
            raise ValueError(f"leaf {name} lies at bytes {offset}-{offset + a.nbytes} of a packed array of "
                             f"{packed.size} bytes")
        a.reshape(-1).view(np.uint8)[:] = packed[offset:offset + a.nbytes]
        out[name] = a
    return out


class _DelayedCommit(ocp.path.atomicity.AtomicRenameTemporaryPath):
    """Orbax's commit of a local save (marker file, then rename), after GUITAR_JAX_TEST_SAVE_DELAY s."""

    async def finalize(self, *args, **kwargs):
        await asyncio.sleep(float(os.environ[SAVE_DELAY_ENV]))
        return await super().finalize(*args, **kwargs)


def _checkpointer() -> ocp.StandardCheckpointer:
    if os.environ.get(SAVE_DELAY_ENV):
        return ocp.StandardCheckpointer(temporary_path_class=_DelayedCommit)
    return ocp.StandardCheckpointer()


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
        # The rings' new rows are sliced where they live and only they are fetched: fetching the
        # whole state moved every 1M-row buffer to the host at every save (GBs per learner on a GPU).
        _write_ring_segments(path.parent, step, state)  # before the commit that makes them count
        stored = _pack(jax.tree.leaves(jax.device_get(_drop_ring_data(state))))
        with _checkpointer() as ckptr:
            ckptr.save(path, stored)
            ckptr.wait_until_finished()
    except Exception as err:
        for tmp in path.parent.glob(f"{path.name}{_TMP}*"):
            shutil.rmtree(tmp, ignore_errors=True)
        last = latest(path.parent) if path.parent.is_dir() else None
        raise CheckpointError(
            f"cannot write checkpoint {path} ({type(err).__name__}: {err}); nothing of it was kept. "
            f"Last complete checkpoint: {last or 'none'}. Free disk space (or fix the folder's permissions), "
            "then resume the run from that checkpoint (python -m guitar_jax.run --resume RUN_DIR)") from err
    _prune_ring_segments(path.parent)
    return path


def _is_orphaned_read(unraisable) -> bool:
    """A tensorstore read that orbax abandoned when another read of the same restore failed: it
    completes after orbax closed its event loop, and its callback (call_soon_threadsafe on the
    closed loop) raises 'Event loop is closed', which Python prints as a bare traceback."""
    if unraisable.exc_type is not RuntimeError or str(unraisable.exc_value) != "Event loop is closed":
        return False
    frames = traceback.extract_tb(unraisable.exc_traceback)
    return bool(frames) and frames[-1].name == "_check_closed" and any(f.name == "call_soon_threadsafe" for f in frames)


class _DropOrphanedReads:
    """sys.unraisablehook that drops `_is_orphaned_read` reports and passes on everything else."""

    def __init__(self, previous):
        self.previous = previous

    def __call__(self, unraisable):
        if not _is_orphaned_read(unraisable):
            self.previous(unraisable)


def _drop_orphaned_reads() -> None:
    if not isinstance(sys.unraisablehook, _DropOrphanedReads):
        sys.unraisablehook = _DropOrphanedReads(sys.unraisablehook)


class _DropUnretrievedReads(logging.Filter):
    """Drops asyncio's 'Task/Future exception was never retrieved' reports (logged when one is
    garbage-collected) of reads of checkpoint folders whose restore already raised CheckpointError:
    the other reads of that restore, which failed as well but were never awaited."""

    def __init__(self):
        super().__init__()
        self.failed: set[str] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        unretrieved = message.partition("\n")[0].endswith("exception was never retrieved")  # Task or Future
        return not (unretrieved and any(p in message for p in self.failed))


_UNRETRIEVED = _DropUnretrievedReads()
logging.getLogger("asyncio").addFilter(_UNRETRIEVED)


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
    path = Path(path)
    incremental = bool(_rings(template)) and _manifest_path(path.parent, step_of(path)).is_file()
    full_template, template = template, (_drop_ring_data(template) if incremental else template)
    with_paths, treedef = jax.tree_util.tree_flatten_with_path(template)
    leaves = [x for _, x in with_paths]
    want = _shapes(leaves)
    hook = sys.unraisablehook
    # Installed before orbax's restore, which closes its event loop before it raises: the reads it
    # abandoned on a failure may report from then on, and the CheckpointError is the one message.
    _drop_orphaned_reads()
    try:
        with ocp.StandardCheckpointer() as ckptr:
            raw = ckptr.restore(Path(path).resolve())
        raw = _unpack({k: np.asarray(v) for k, v in raw.items()})
    except Exception as err:  # orbax raises several types for missing, truncated or corrupt files
        _UNRETRIEVED.failed.add(str(Path(path).resolve()))
        raise CheckpointError(
            f"checkpoint {path} cannot be restored into this run's state ({type(err).__name__}: {err}); "
            f"delete that folder to resume from the one before it, or start a new run") from err
    sys.unraisablehook = hook  # a restore that succeeded abandoned no reads
    names = {_name(i): jax.tree_util.keystr(p) for i, (p, _) in enumerate(with_paths)}
    problems = [f"{len(raw)} stored arrays there, {len(want)} here"] if set(raw) != set(want) else []
    problems += [f"{names[k]} is {raw[k].dtype}{list(raw[k].shape)} there, {dtype}{list(shape)} here"
                 for k, (shape, dtype) in want.items() if k in raw and (raw[k].shape, raw[k].dtype) != (shape, dtype)]
    if problems:
        shown = "; ".join(problems[:3]) + (f"; and {len(problems) - 3} more" if len(problems) > 3 else "")
        raise CheckpointError(
            f"checkpoint {path} holds another state than this run's ({shown}): it was written by a run of "
            f"another config or version; resume it with the config.json it was made with, or start a new run")
    out = []
    for i, x in enumerate(leaves):
        r = raw.get(_name(i))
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
    restored = jax.tree.unflatten(treedef, out)
    return _rebuild_rings(path, restored, full_template) if incremental else restored


# --- replay buffers, saved incrementally (see the module docstring) -----------------------------

_RING_DIR = "replay"


def _is_ring(x) -> bool:
    return getattr(type(x), "ring_checkpoint", False)


def _rings(state) -> dict:
    """{tree path: ring-buffer node} of `state`."""
    flat, _ = jax.tree_util.tree_flatten_with_path(state, is_leaf=_is_ring)
    return {jax.tree_util.keystr(p): x for p, x in flat if _is_ring(x)}


def _map_rings(state, fn):
    """state with every ring-buffer node replaced by fn(path, node)."""
    def visit(path, x):
        return fn(jax.tree_util.keystr(path), x) if _is_ring(x) else x
    return jax.tree_util.tree_map_with_path(visit, state, is_leaf=_is_ring)


def _drop_ring_data(state):
    """state with the rings' data leaves as zero-size arrays: orbax skips them (they are segments)."""
    return _map_rings(state, lambda _, r: r.replace(data=jax.tree.map(lambda d: np.zeros((0,), d.dtype), r.data)))


def _ring_scalar(x, what: str, name: str) -> int:
    """The one value of a ring's pos/size/inserted, equal over its leading (seed, sweep) axes."""
    a = np.asarray(x).reshape(-1)
    if a.size == 0 or np.any(a != a[0]):
        raise CheckpointError(f"replay buffer {name}: {what} differs across its leading axes ({np.unique(a)[:4]}...); "
                              "incremental checkpoints need the seeds' buffers to fill in step")
    return int(a[0])


def _manifest_path(directory: Path, step: int) -> Path:
    return Path(directory) / _RING_DIR / f"manifest-{step:09d}.json"


def _previous_manifest(directory: Path, step: int) -> dict | None:
    """The manifest of the newest complete checkpoint before `step` (None if it has none)."""
    done = [p for p in Path(directory).glob(f"{_PREFIX}*") if p.is_dir() and p.name[len(_PREFIX):].isdigit()
            and step_of(p) < step]
    if not done:
        return None
    path = _manifest_path(directory, step_of(max(done, key=step_of)))
    return json.loads(path.read_text()) if path.is_file() else None


def _live_segments(segments: list, capacity: int) -> list:
    """The segments some row of the rebuilt buffer still comes from (later ones overwrite earlier)."""
    covered, keep = np.zeros(capacity, bool), []
    for seg in reversed(segments):
        _, start, end = seg
        if not covered[start:end].all():
            keep.append(seg)
        covered[start:end] = True
    return keep[::-1]


def _write_ring_segments(directory: Path, step: int, state) -> None:
    """Segments of the rows each ring got since the previous checkpoint, and this step's manifest."""
    rings = _rings(state)
    if not rings:
        return
    ring_dir = Path(directory) / _RING_DIR
    ring_dir.mkdir(parents=True, exist_ok=True)
    previous = (_previous_manifest(directory, step) or {}).get("rings", {})
    manifest = {}
    for n, (name, ring) in enumerate(sorted(rings.items())):
        axis = np.ndim(ring.pos)
        leaves = jax.tree.leaves(ring.data)  # device arrays stay there: _rows fetches the slices
        capacity = np.shape(leaves[0])[axis]
        pos, inserted = _ring_scalar(ring.pos, "pos", name), _ring_scalar(ring.inserted, "inserted", name)
        old = previous.get(name)
        # Rows never written are the zeros the buffer starts with, and the rebuild's too.
        new_rows = inserted - old["inserted"] if old and old["capacity"] == capacity else min(inserted, capacity)
        if new_rows >= capacity or new_rows < 0 or not old:
            spans = [(0, capacity)] if new_rows >= capacity or new_rows < 0 else [(0, new_rows)]
            segments = []
        else:
            start = (pos - new_rows) % capacity
            spans = [(start, start + new_rows)] if start + new_rows <= capacity else \
                [(start, capacity), (0, pos)]
            spans = [(a, b) for a, b in spans if b > a]
            segments = old["segments"]
        for a, b in spans:
            stem = f"ring{n}-{step:09d}-{a:09d}-{b:09d}"
            for i, leaf in enumerate(leaves):
                tmp = ring_dir / f"{stem}-{i:03d}.tmp.npy"
                np.save(tmp, _rows(leaf, a, b, axis))
                os.replace(tmp, ring_dir / f"{stem}-{i:03d}.npy")
            segments = segments + [[stem, a, b]]
        manifest[name] = {"capacity": capacity, "leaves": len(leaves), "inserted": inserted,
                          "segments": _live_segments(segments, capacity)}
    tmp = _manifest_path(directory, step).with_suffix(".tmp")
    tmp.write_text(json.dumps({"format": 1, "rings": manifest}))
    os.replace(tmp, _manifest_path(directory, step))


def _rows(leaf, start: int, stop: int, axis: int) -> np.ndarray:
    """leaf's rows start:stop along `axis`, on the host."""
    if isinstance(leaf, jax.Array) and stop - start < np.shape(leaf)[axis]:
        # Sliced on its device, then only the slice is fetched (one compile per row count: the start is an operand).
        return np.asarray(jax.lax.dynamic_slice_in_dim(leaf, np.int32(start), stop - start, axis=axis))
    # A host array, or every row: fetched as it is, with no copy on the device.
    return np.asarray(leaf)[(slice(None),) * axis + (slice(start, stop),)]


def _prune_ring_segments(directory: Path) -> None:
    """Removes manifests of checkpoints that do not exist (a killed save) and segments that no
    complete checkpoint's manifest names."""
    ring_dir = Path(directory) / _RING_DIR
    if not ring_dir.is_dir():
        return
    steps = {step_of(p) for p in Path(directory).glob(f"{_PREFIX}*") if p.is_dir() and p.name[len(_PREFIX):].isdigit()}
    named = set()
    for path in ring_dir.glob("manifest-*.json"):
        if int(path.stem.split("-")[1]) not in steps:
            path.unlink(missing_ok=True)
            continue
        for ring in json.loads(path.read_text())["rings"].values():
            named.update(f"{stem}-{i:03d}.npy" for stem, _, _ in ring["segments"] for i in range(ring["leaves"]))
    for path in ring_dir.glob("*.npy"):
        if path.name not in named:
            path.unlink(missing_ok=True)


def _rebuild_rings(path: Path, restored, template):
    """restored (rings without data) with each ring's data rebuilt from the manifest's segments."""
    manifest = json.loads(_manifest_path(path.parent, step_of(path)).read_text())["rings"]
    ring_dir = path.parent / _RING_DIR

    def rebuild(name, ring):
        if name not in manifest:
            raise CheckpointError(f"checkpoint {path}: its replay manifest has no buffer {name}; "
                                  "delete that folder to resume from the one before it, or start a new run")
        entry, axis = manifest[name], np.ndim(ring.pos)
        want = template_rings[name].data
        leaves = [np.zeros(np.shape(x), np.asarray(x).dtype) for x in jax.tree.leaves(want)]
        for stem, a, b in entry["segments"]:
            for i, leaf in enumerate(leaves):
                seg_path = ring_dir / f"{stem}-{i:03d}.npy"
                try:
                    seg = np.load(seg_path)
                except (OSError, ValueError) as err:
                    raise CheckpointError(f"checkpoint {path}: replay segment {seg_path} cannot be read ({err}); "
                                          "delete that checkpoint folder to resume from the one before it, "
                                          "or start a new run") from err
                index = (slice(None),) * axis + (slice(a, b),)
                if leaf[index].shape != seg.shape:
                    raise CheckpointError(f"checkpoint {path}: replay segment {seg_path} holds {seg.shape}, the "
                                          f"run's buffer wants {leaf[index].shape}: a checkpoint of another config")
                leaf[index] = seg
        return ring.replace(data=jax.tree.unflatten(jax.tree.structure(want), leaves))

    template_rings = _rings(template)
    return _map_rings(restored, rebuild)
