"""The dataset file format: one numpy `.npz` (no pickle) of per-transition arrays plus metadata.

A dataset is a set of whole (or `max_t`-cut) episodes recorded on one model. Row i holds the
state the action was chosen in (`obs`, `qpos`, `qvel`, `t`, `goal`), the action actually executed
(after any tremble), and what followed (`next_obs`, `reward`, `done`, `truncation`). The metadata
names the model by its fingerprint so that a dataset is never used with a different model
by accident (`Dataset.check_env`).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import jax.numpy as jnp
import numpy as np

from guitar_jax.envs.model_check import ModelMismatchError, check_model
from guitar_jax.types import Transition
from guitar_jax.version import __version__

FORMAT_VERSION = 1

# name -> (dtype, trailing shape given as metadata keys or None for scalars per row)
_FLOAT = np.float32
_ARRAYS: dict[str, tuple[Any, tuple[str, ...]]] = {
    "obs": (_FLOAT, ("obs_size",)),
    "action": (_FLOAT, ("action_size",)),
    "next_obs": (_FLOAT, ("obs_size",)),
    "qpos": (_FLOAT, ("nq",)),
    "qvel": (_FLOAT, ("nv",)),
    "t": (np.int32, ()),
    "episode_id": (np.int32, ()),
    "reward": (_FLOAT, ()),
    "done": (_FLOAT, ()),
    "truncation": (_FLOAT, ()),
    "trembled": (np.bool_, ()),
}
_GOAL = ("goal", (_FLOAT, ("goal_size",)))
_META_KEY = "meta"


def _umask() -> int:
    """The process's umask (os.umask can only be read by setting it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class DatasetError(ValueError):
    """A dataset file or array set that is unreadable or inconsistent; the message names both."""


# A dataset recorded on another model than its env: the reset buffer's error, so callers catch one type.
EnvMismatchError = ModelMismatchError


def package_version() -> str:
    """The version of guitar_jax that writes the dataset."""
    return __version__


@dataclasses.dataclass(frozen=True)
class DatasetMeta:
    """Provenance of a dataset; stored as one JSON string inside the `.npz`.

    Attributes:
      env: registry name of the env the data was recorded on.
      fingerprint: that env's model fingerprint (`env.fingerprint`).
      nq: qpos width of the model.
      nv: qvel width of the model.
      obs_size: observation width.
      action_size: action width.
      goal_size: goal width (0 when the env has no goal).
      policy: policy name or file the data came from ("random" for uniform actions).
      tremble: probability that the policy's action was replaced by a uniform random one.
      seed: PRNG seed of the collection.
      n: number of transitions stored.
      version: guitar_jax version that wrote the data.
      created: UTC ISO-8601 time of creation.
      extra: anything else worth keeping (max_t, deterministic, num_envs, setting name, ...).
    """

    env: str
    fingerprint: str
    nq: int
    nv: int
    obs_size: int
    action_size: int
    goal_size: int
    policy: str
    tremble: float
    seed: int
    n: int
    version: str = dataclasses.field(default_factory=package_version)
    created: str = dataclasses.field(
        default_factory=lambda: datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    )
    extra: dict = dataclasses.field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps({"format_version": FORMAT_VERSION, **dataclasses.asdict(self)}, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> "DatasetMeta":
        raw = json.loads(text)
        if not isinstance(raw, dict):
            raise ValueError(f"metadata is a JSON {type(raw).__name__}, not an object")
        raw.pop("format_version", None)
        names = {f.name for f in dataclasses.fields(cls)}
        missing = sorted(
            f.name
            for f in dataclasses.fields(cls)
            if f.name not in raw and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        )
        if missing:
            raise ValueError(f"metadata lacks {missing}")
        unknown = sorted(set(raw) - names)
        if unknown:
            raise ValueError(f"metadata has unknown keys {unknown}")
        return cls(**raw)


@dataclasses.dataclass(frozen=True, eq=False)
class Dataset:
    """Transitions recorded on one model, held as host numpy arrays (N rows).

    Attributes:
      obs: [N, obs] observation the action was chosen at.
      action: [N, act] action actually executed (after tremble), in [-1, 1].
      next_obs: [N, obs] observation after the step, before any auto-reset.
      qpos: [N, nq] positions of the state at `obs`.
      qvel: [N, nv] velocities of the state at `obs`.
      t: [N] int32 step index of `obs` within its episode.
      episode_id: [N] int32 episode index, unique per episode, rows of an episode contiguous.
      reward: [N] ground-truth reward of the step.
      done: [N] 1.0 where the episode ended at this step (termination or time limit).
      truncation: [N] 1.0 where it ended by the time limit only.
      trembled: [N] bool, True where the tremble replaced the policy's action.
      meta: provenance (`DatasetMeta`).
      goal: [N, g] goal of the episode (maze envs), else None.
    """

    obs: np.ndarray
    action: np.ndarray
    next_obs: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    t: np.ndarray
    episode_id: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    truncation: np.ndarray
    trembled: np.ndarray
    meta: DatasetMeta
    goal: np.ndarray | None = None

    def __post_init__(self):
        # Coerce to the stored dtypes once, so that equality after a round trip is exact.
        for name, (dtype, _) in self._specs().items():
            value = getattr(self, name)
            if isinstance(value, np.ndarray) and value.dtype == dtype:
                continue
            try:
                object.__setattr__(self, name, np.asarray(value, dtype=dtype))
            except (TypeError, ValueError) as err:
                raise DatasetError(f"array '{name}' cannot be read as {np.dtype(dtype).name}: {err}") from err
        _validate(self)

    def _specs(self) -> dict:
        specs = dict(_ARRAYS)
        if self.goal is not None:
            specs[_GOAL[0]] = _GOAL[1]
        return specs

    def __len__(self) -> int:
        return int(self.obs.shape[0])

    @property
    def num_episodes(self) -> int:
        return int(np.unique(self.episode_id).size)

    def arrays(self) -> dict[str, np.ndarray]:
        """Every stored array by name (goal only when present)."""
        return {name: getattr(self, name) for name in self._specs()}

    # ----------------------------------------------------------------------------- file I/O
    def save(self, path: str | Path) -> Path:
        """Writes the dataset to `path` atomically: a temp file in the same folder, then os.replace.

        A failure at any point leaves an existing file at `path` untouched and no temp file behind.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes it 0600; give it a plain file's mode
            with os.fdopen(fd, "wb") as handle:
                # np.savez on a file object never appends ".npz" to the name.
                np.savez(handle, **self.arrays(), **{_META_KEY: np.array(self.meta.to_json())})
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(tmp_name, path)
        except BaseException:
            try:
                os.unlink(tmp_name)
            except FileNotFoundError:
                pass
            raise
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Dataset":
        """Reads and validates a file written by `save`.

        Raises:
          FileNotFoundError: no file at `path`.
          DatasetError: truncated or corrupt file, a missing key, inconsistent shapes or
            lengths, or non-finite values; the message names the file and the problem.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"dataset file {path} does not exist")
        try:
            with np.load(path, allow_pickle=False) as npz:
                keys = set(npz.files)
                if _META_KEY not in keys:
                    raise DatasetError(f"lacks the '{_META_KEY}' entry")
                meta_text = npz[_META_KEY]
                if meta_text.dtype.kind != "U" or meta_text.shape != ():
                    raise DatasetError(f"'{_META_KEY}' entry is not a JSON string")
                try:
                    meta = DatasetMeta.from_json(str(meta_text[()]))
                except (ValueError, TypeError) as err:
                    raise DatasetError(f"'{_META_KEY}' entry is invalid ({err})") from err
                needed = list(_ARRAYS) + ([_GOAL[0]] if meta.goal_size > 0 else [])
                missing = [name for name in needed if name not in keys]
                if missing:
                    raise DatasetError(f"lacks the array(s) {missing}")
                arrays = {name: npz[name] for name in needed}
        except DatasetError as err:
            raise DatasetError(f"dataset file {path}: {err}") from err
        except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError, TypeError, json.JSONDecodeError) as err:
            # np.load reports truncation and corruption through several exception types
            raise DatasetError(
                f"dataset file {path} is truncated or corrupt ({type(err).__name__}: {err}); "
                "delete it and collect it again"
            ) from err
        try:
            return cls(meta=meta, **arrays)
        except DatasetError as err:
            raise DatasetError(f"dataset file {path}: {err}") from err

    # ----------------------------------------------------------------------------- model checks
    def check_env(self, env, *, same_model: bool = True) -> None:
        """Refuses an env whose model differs from the one the data was recorded on.

        Args:
          env: an env with `name`, `fingerprint`, `nq`, `nv`, `observation_size`, `action_size`.
          same_model: also require the same model fingerprint. Keep it on wherever states are
            restored (reset buffers); turn it off only for data that is deliberately from another
            model and is used through obs/action alone (e.g. a misspecified expert for the
            discriminator, or FILTER's expert resets in a same-sized morphology).

        Raises:
          ModelMismatchError (a ValueError): naming the dataset's env and fingerprint and the env's.
        """
        m = self.meta
        check_model("dataset", m.env, m.fingerprint, env, nq=m.nq, nv=m.nv, obs_size=m.obs_size,
                    action_size=m.action_size, same_model=same_model,
                    fix=f"Use a dataset collected on '{env.name}' (python -m guitar_jax.data collect --env {env.name} ...).")

    # ----------------------------------------------------------------------------- views
    def transitions(self) -> Transition:
        """All rows as a device `Transition` with leading axis [N]."""
        return Transition(
            obs=jnp.asarray(self.obs),
            action=jnp.asarray(self.action),
            reward=jnp.asarray(self.reward),
            discount=jnp.asarray(1.0 - self.done * (1.0 - self.truncation)),
            next_obs=jnp.asarray(self.next_obs),
            truncation=jnp.asarray(self.truncation),
        )

    def states(self) -> tuple[jnp.ndarray, ...]:
        """Reset-buffer states: (qpos [N, nq], qvel [N, nv], t [N]) plus goal [N, g] when present."""
        out = (jnp.asarray(self.qpos), jnp.asarray(self.qvel), jnp.asarray(self.t))
        return out + ((jnp.asarray(self.goal),) if self.goal is not None else ())

    def select(self, rows: np.ndarray) -> "Dataset":
        """The dataset of the given row indices [M] (order kept); metadata n updated."""
        rows = np.asarray(rows)
        arrays = {name: value[rows] for name, value in self.arrays().items()}
        meta = dataclasses.replace(self.meta, n=int(arrays["obs"].shape[0]))
        return Dataset(meta=meta, **arrays)

    def take(self, n: int) -> "Dataset":
        """The first n transitions in storage order (the start of the first episodes).

        The paper's finite-expert settings (50 Ant, 100 Humanoid pairs, "less than one full
        episode") are the first pairs of an expert roll-out.
        """
        if not 0 < n <= len(self):
            raise ValueError(f"take(n={n}): n must lie in [1, {len(self)}] for this dataset of {len(self)} rows")
        head = self.select(np.arange(n))
        meta = dataclasses.replace(head.meta, extra={**head.meta.extra, "take_of": len(self)})
        return dataclasses.replace(head, meta=meta)

    def summary(self) -> dict:
        """Counts and ground-truth returns, for `python -m guitar_jax.data info`."""
        ends = self.done > 0
        returns = np.bincount(self.episode_id - self.episode_id.min(), weights=self.reward.astype(np.float64))
        lengths = np.bincount(self.episode_id - self.episode_id.min())
        present = lengths > 0
        return {
            "n": len(self),
            "episodes": self.num_episodes,
            "ended_episodes": int(ends.sum()),
            "terminated": int((ends & (self.truncation == 0)).sum()),
            "episode_length_mean": float(lengths[present].mean()),
            "episode_return_mean": float(returns[present].mean()),
            "episode_return_std": float(returns[present].std()),
            "trembled_fraction": float(self.trembled.mean()),
            "reward_mean": float(self.reward.mean()),
        }


def _validate(ds: Dataset) -> None:
    """Shapes, lengths, finiteness and flag values of a dataset; raises DatasetError."""
    m = ds.meta
    if not isinstance(m, DatasetMeta):
        raise DatasetError(f"meta must be a DatasetMeta, got {type(m).__name__}")
    if (ds.goal is None) != (m.goal_size == 0):
        raise DatasetError(
            f"goal array {'absent' if ds.goal is None else 'present'} but metadata goal_size is {m.goal_size}"
        )
    n = ds.obs.shape[0] if ds.obs.ndim >= 1 else -1
    if n == 0:
        raise DatasetError("dataset has no rows")
    for name, (_, trailing) in ds._specs().items():
        value = getattr(ds, name)
        want = tuple(int(getattr(m, key)) for key in trailing)
        if value.ndim != 1 + len(want) or tuple(value.shape[1:]) != want:
            raise DatasetError(f"array '{name}' has shape {value.shape}, expected [N{''.join(', ' + str(w) for w in want)}]")
        if value.shape[0] != n:
            raise DatasetError(f"inconsistent lengths: '{name}' has {value.shape[0]} rows, 'obs' has {n}")
        if value.dtype.kind == "f":
            bad = ~np.isfinite(value)
            if bad.any():
                first = int(np.argwhere(bad)[0][0])
                raise DatasetError(f"array '{name}' has {int(bad.sum())} NaN/inf value(s), the first in row {first}")
    if n != m.n:
        raise DatasetError(f"metadata says n={m.n} but the arrays have {n} rows")
    for name in ("done", "truncation"):
        value = getattr(ds, name)
        if not np.isin(value, (0.0, 1.0)).all():
            raise DatasetError(f"array '{name}' holds values other than 0 and 1")
    if (ds.truncation > ds.done).any():
        raise DatasetError("'truncation' is set on a row where 'done' is not")
    if (ds.t < 0).any():
        raise DatasetError("'t' has negative step indices")
    if (ds.episode_id < 0).any():
        raise DatasetError("'episode_id' has negative ids")
    if (np.abs(ds.action) > 1.0 + 1e-6).any():
        raise DatasetError("'action' has values outside [-1, 1]")
