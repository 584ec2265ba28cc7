"""Collection: roll a policy with tremble in the batched env and record whole episodes.

`collect_settings` turns the paper's settings (`settings.DatasetSetting`) into datasets and is the
one place of the dataset cache: each setting's file is keyed by the setting, the env's model
fingerprint and the policy file's hash, so a changed model or a retrained expert never serves
stale data.

One jitted function runs `chunk_steps` env steps in a `lax.scan` over a `TrainEnv` (which batches,
limits and auto-resets the env). The host stitches the chunks into episodes, keeps whole episodes
in the order they started (so that short episodes are not favoured), and stops once the first
episodes by start hold at least `n` transitions.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
import math
import time
from pathlib import Path
from typing import Any, Callable

import chex
import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.policy import PolicyNetwork, PolicyParams, load_policy
from guitar_jax.data.format import FORMAT_VERSION, Dataset, DatasetMeta
from guitar_jax.envs import make_env
from guitar_jax.envs.rollout import rollout
from guitar_jax.envs.wrapper import TrainEnv
from guitar_jax.experts.recipes import RECIPES
from guitar_jax.paths import cache_dir

log = logging.getLogger(__name__)

RANDOM = "random"
EXPERTS_DIR = Path(__file__).resolve().parents[1] / "experts" / "params"


@dataclasses.dataclass(frozen=True)
class NamedPolicy:
    """A policy with the name recorded in dataset metadata.

    Attributes:
      name: shipped expert name, file path, or "random".
      network: sizes of the policy; None for the uniform random policy.
      params: its parameters; None for the uniform random policy.
      meta: provenance stored with the policy file (training env, steps, ...).
      sha256: hash of the policy file ("" when not from a file), keys dataset caches.
    """

    name: str
    network: PolicyNetwork | None = None
    params: PolicyParams | None = None
    meta: dict = dataclasses.field(default_factory=dict)
    sha256: str = ""

    @property
    def is_random(self) -> bool:
        return self.network is None


@dataclasses.dataclass(frozen=True)
class CollectConfig:
    """How a dataset is collected.

    Attributes:
      n: minimum number of transitions; whole episodes are kept, so the result has n or a few more.
      tremble: probability that each action is replaced by one uniform in [-1, 1].
      seed: PRNG seed; the same seed gives the same dataset.
      num_envs: envs stepped in parallel.
      max_t: cut each episode after this many steps (the time-constraint maze: T=50); None: the
        env's own episode length.
      deterministic: act with the policy's mode tanh(mean) instead of sampling.
      chunk_steps: env steps per jitted call; None: the (cut) episode length, at most 1000, or less
        where n / num_envs is smaller (rounded up to a power of two).
    """

    n: int
    tremble: float = 0.0
    seed: int = 0
    num_envs: int = 64
    max_t: int | None = None
    deterministic: bool = True
    chunk_steps: int | None = None

    def __post_init__(self):
        if int(self.n) < 1:
            raise ValueError(f"n={self.n}: collect at least one transition")
        if not 0.0 <= float(self.tremble) <= 1.0:
            raise ValueError(f"tremble={self.tremble}: a probability in [0, 1] is needed")
        if int(self.num_envs) < 1:
            raise ValueError(f"num_envs={self.num_envs}: at least one env is needed")
        if self.max_t is not None and int(self.max_t) < 1:
            raise ValueError(f"max_t={self.max_t}: give a positive step count or None")
        if self.chunk_steps is not None and int(self.chunk_steps) < 1:
            raise ValueError(f"chunk_steps={self.chunk_steps}: give a positive step count or None")


def shipped_policies() -> list[str]:
    """Names of the expert policies shipped in guitar_jax/experts/params/."""
    return sorted(p.stem for p in EXPERTS_DIR.glob("*.msgpack")) if EXPERTS_DIR.is_dir() else []


def load_named_policy(name_or_path: str | Path) -> NamedPolicy:
    """Resolves "random", a policy file path, or a shipped expert name to a `NamedPolicy`.

    Raises:
      FileNotFoundError: no such file or shipped expert; the message lists the shipped names.
    """
    text = str(name_or_path)
    if text == RANDOM:
        return NamedPolicy(RANDOM)
    path = Path(text)
    if not (path.is_file() or path.suffix == ".msgpack" or "/" in text):
        path = EXPERTS_DIR / f"{text}.msgpack"
    if not path.is_file():
        shipped = shipped_policies()
        listed = f"Shipped experts: {', '.join(shipped) if shipped else 'none yet'}"
        if text in RECIPES:
            fix = (f"{listed}. It has a recipe: train it with `python -m guitar_jax.experts.train {text}` "
                   f"(PPO, {RECIPES[text].env_steps:,} env steps: minutes on a GPU, many hours on a CPU), "
                   f"which writes {path}; or use 'random' or a path to a .msgpack policy file.")
        else:
            fix = (f"{listed}; or use 'random' or a path to a .msgpack policy file (written by "
                   f"guitar_jax.policy.save_policy); recipes to train: {', '.join(sorted(RECIPES))} "
                   "(python -m guitar_jax.experts.train NAME).")
        raise FileNotFoundError(f"policy '{text}' not found (looked for {path}). {fix}")
    network, params, meta = load_policy(path)
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    return NamedPolicy(text, network, params, meta, sha)


def _as_named(policy: Any, name: str | None) -> NamedPolicy:
    if isinstance(policy, NamedPolicy):
        return dataclasses.replace(policy, name=name) if name else policy
    if isinstance(policy, (str, Path)):
        return _as_named(load_named_policy(policy), name)
    if isinstance(policy, tuple) and len(policy) == 2 and isinstance(policy[0], PolicyNetwork):
        return NamedPolicy(name or "unnamed", policy[0], policy[1])
    raise TypeError(
        f"policy must be (PolicyNetwork, PolicyParams), a NamedPolicy, a name/path or 'random'; got {type(policy).__name__}"
    )


@functools.lru_cache(maxsize=8)
def _chunk_fn(env, num_envs: int, limit: int, network: PolicyNetwork | None, deterministic: bool,
              steps: int) -> tuple[Any, Callable, Callable]:
    """(TrainEnv, jitted reset, jitted chunk) for one env/batch/limit/policy shape; compiled once, reused.

    The chunk maps (state, key, params, tremble) -> (state, key, records) with records [steps, B, ...].
    `limit` is the wrapper's episode length: a cut at max_t resets the env right there, so no steps
    past the cut are simulated.
    """
    venv = TrainEnv(env, num_envs=num_envs, episode_length=limit)
    act_size = env.action_size
    goal_size = int(getattr(env, "goal_size", 0))

    def keys(key, _):  # the per-step keys (policy, tremble flip, random action) of one key chain
        key, k_pol, k_flip, k_rand = jax.random.split(key, 4)
        return key, (k_pol, k_flip, k_rand)

    def record(state, action, trembled, nxt):
        rec = {
            "obs": state.obs,
            "action": action,
            "next_obs": nxt.info["last_obs"],
            "qpos": state.pipeline_state.qpos,
            "qvel": state.pipeline_state.qvel,
            "t": state.info["t"].astype(jnp.int32),
            "reward": nxt.reward,
            "done": nxt.done,
            "truncation": nxt.info["truncation"],
            "trembled": trembled,
        }
        if goal_size:  # the env keeps the episode goal [B, g] in info (empty for locomotion)
            rec["goal"] = state.info["goal"]
        return rec

    @jax.jit
    def chunk(state, key, params, p):
        def act(state, ks):
            k_pol, k_flip, k_rand = ks
            if network is None:
                action = jax.random.uniform(k_pol, (num_envs, act_size), minval=-1.0, maxval=1.0)
            else:
                action = network.act(params, state.obs, k_pol, deterministic=deterministic)
            trembled = jax.random.uniform(k_flip, (num_envs,)) < p
            random_action = jax.random.uniform(k_rand, (num_envs, act_size), minval=-1.0, maxval=1.0)
            return jnp.where(trembled[:, None], random_action, action), trembled

        key, step_keys = jax.lax.scan(keys, key, None, length=steps)
        # Refreshed after the record: every recorded episode starts from its own draw (a no-op but in the pool).
        state, rec = rollout(venv.step, act, record, state, step_keys, carry=venv.refresh)
        return state, key, rec

    return venv, jax.jit(venv.reset), chunk


def collect(
    env,
    policy,
    n: int,
    tremble: float = 0.0,
    seed: int = 0,
    *,
    num_envs: int = 64,
    max_t: int | None = None,
    deterministic: bool = True,
    chunk_steps: int | None = None,
    policy_name: str | None = None,
    extra: dict | None = None,
) -> Dataset:
    """Rolls `policy` with tremble from the env's start distribution and records whole episodes.

    Args:
      env: an unbatched guitar_jax env (`gj.make_env(name)`).
      policy: (PolicyNetwork, PolicyParams), a `NamedPolicy`, a shipped name / file path, or "random".
      n, tremble, seed, num_envs, max_t, deterministic, chunk_steps: see `CollectConfig`.
      policy_name: name stored in the metadata (default: the NamedPolicy's name).
      extra: more provenance to store in `meta.extra` (e.g. the setting name).

    Returns:
      A `Dataset` of at least n transitions in whole episodes (cut at max_t where given), ordered
      by episode start; episode ids 0..E-1.
    """
    cfg = CollectConfig(n, tremble, seed, num_envs, max_t, deterministic, chunk_steps)
    pol = _as_named(policy, policy_name)
    if not pol.is_random and (pol.network.obs_size, pol.network.action_size) != (env.observation_size, env.action_size):
        raise ValueError(
            f"policy '{pol.name}' takes obs {pol.network.obs_size} -> action {pol.network.action_size} but env "
            f"'{env.name}' has obs {env.observation_size}, action {env.action_size}; use a policy trained on '{env.name}'"
        )
    limit = min(int(env.episode_length), int(cfg.max_t)) if cfg.max_t else int(env.episode_length)
    # Chunks of a full episode, but no longer than the rows a slot must give when n is small
    # (rounded up to a power of two so that similar n share one compiled chunk).
    steps = int(cfg.chunk_steps or min(limit, 1000, 1 << max(0, math.ceil(cfg.n / cfg.num_envs) - 1).bit_length()))
    B = int(cfg.num_envs)
    venv, reset, chunk = _chunk_fn(env, B, limit, pol.network, bool(cfg.deterministic), steps)

    key_reset, key = jax.random.split(jax.random.key(int(cfg.seed)))
    state = reset(key_reset)
    params = pol.params if not pol.is_random else jnp.zeros(())
    p = jnp.float32(cfg.tremble)

    stitcher = _Stitcher(B, cfg.n, limit)
    # Every episode ends within `limit` steps, so the first episodes by start hold n rows by
    # about n/B + 2*limit steps; far past that something is wrong with the env's episode ends.
    max_steps = 4 * (math.ceil(cfg.n / B) + 2 * limit) + steps
    while not stitcher.ready():
        if stitcher.steps >= max_steps:
            raise RuntimeError(
                f"collect on '{env.name}': {stitcher.steps} steps without {cfg.n} transitions in whole episodes; "
                "do the env's episodes end (done) within env.episode_length?"
            )
        state, key, rec = chunk(state, key, params, p)
        stitcher.add(jax.device_get(rec))
    arrays = stitcher.result()

    goal = arrays.pop("goal", None)
    meta = DatasetMeta(
        env=env.name,
        fingerprint=env.fingerprint,
        nq=int(env.nq),
        nv=int(env.nv),
        obs_size=int(env.observation_size),
        action_size=int(env.action_size),
        goal_size=0 if goal is None else int(goal.shape[-1]),
        policy=pol.name,
        tremble=float(cfg.tremble),
        seed=int(cfg.seed),
        n=int(arrays["obs"].shape[0]),
        extra={
            "n_requested": int(cfg.n),
            "num_envs": B,
            "max_t": cfg.max_t,
            "deterministic": bool(cfg.deterministic) and not pol.is_random,
            "episode_length": int(env.episode_length),
            "chunk_steps": steps,
            "policy_sha256": pol.sha256,
            "policy_meta": pol.meta,
            **(extra or {}),
        },
    )
    return Dataset(meta=meta, goal=goal, **arrays)


def cache_path(setting, fingerprint: str, policy_sha256: str, root: Path | None = None) -> Path:
    """Cache file of a setting, keyed by everything that determines its content."""
    blob = json.dumps(
        {"setting": dataclasses.asdict(setting), "fingerprint": fingerprint, "policy": policy_sha256,
         "format": FORMAT_VERSION},
        sort_keys=True,
    )
    digest = hashlib.sha256(blob.encode()).hexdigest()[:16]
    return Path(root or cache_dir()) / "datasets" / f"{setting.name}-{digest}.npz"


def collect_settings(settings, *, cache_root: str | Path | None = None, regenerate: bool = False) -> list[Dataset]:
    """The dataset of each `settings.DatasetSetting`: loaded from the cache, or collected and cached.

    Every setting's policy is loaded (once) before anything is collected, so a policy that is not
    shipped fails at once, not after minutes of collecting another set.

    Raises:
      FileNotFoundError: a setting's policy is not shipped (lists the shipped ones).
    """
    policies = [load_named_policy(s.policy) for s in settings]
    root = Path(cache_root) if cache_root else None
    out = []
    for setting, policy in zip(settings, policies):
        env = make_env(setting.env)
        path = cache_path(setting, env.fingerprint, policy.sha256, root)
        if regenerate or not path.is_file():
            # First use: minutes on a CPU for the 100k-pair sets, so the CLI says what it is doing.
            log.info("dataset %s: collecting %s transitions with policy %s on %s (first use, done once) ...",
                     setting.name, f"{setting.n:,}", setting.policy, setting.env)
            t0 = time.time()
            ds = collect(
                env, policy, setting.n, setting.tremble, setting.seed, num_envs=setting.num_envs,
                max_t=setting.max_t, deterministic=setting.deterministic,
                extra={"setting": setting.name, "role": setting.role, "learner_env": setting.learner_env},
            )
            ds = ds.take(setting.take) if setting.take is not None else ds
            ds.save(path)
            log.info("dataset %s: collected in %.0f s, cached at %s", setting.name, time.time() - t0, path)
        else:
            ds = Dataset.load(path)
        ds.check_env(env)
        out.append(ds)
    return out


class _Stitcher:
    """Host-side assembly of [steps, B] chunks into whole episodes ordered by (start step, env slot)."""

    def __init__(self, num_envs: int, n: int, limit: int | None = None):
        self.B, self.n, self.limit = num_envs, n, limit
        self.steps = 0
        self.rows: list[dict] = []  # kept rows of each chunk, flattened, with episode keys
        self.count = np.zeros(num_envs, np.int64)  # episodes begun before the current one, per slot
        self.episodes: dict[tuple[int, int], list] = {}  # (slot, k) -> [start, length, complete]

    def add(self, rec: dict) -> None:
        L = rec["obs"].shape[0]
        chex.assert_shape(rec["done"], (L, self.B))
        # The wrapper ends episodes at termination or its limit min(H, max_t), then auto-resets.
        if self.limit is not None and rec["t"].max() >= self.limit:
            raise RuntimeError(f"the env wrapper ran an episode past its limit of {self.limit} steps")
        done = rec["done"] > 0
        k = self.count[None, :] + np.cumsum(done, axis=0) - done  # [L, B] episode index per slot
        step = np.broadcast_to(self.steps + np.arange(L)[:, None], (L, self.B))
        slot = np.broadcast_to(np.arange(self.B)[None, :], (L, self.B))
        self.count += done.sum(axis=0)
        fields = {name: value.reshape((L * self.B,) + value.shape[2:]) for name, value in rec.items()}
        fields["_slot"], fields["_k"], fields["_step"] = slot.ravel(), k.ravel(), step.ravel()
        self.rows.append(fields)
        self.steps += L
        # per episode touched in this chunk: first step, rows added, whether it ended
        key = fields["_k"] * self.B + fields["_slot"]
        uniq, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
        first = np.full(uniq.shape, np.iinfo(np.int64).max)
        np.minimum.at(first, inverse, fields["_step"])
        ended = np.zeros(uniq.shape, bool)
        np.logical_or.at(ended, inverse, fields["done"] > 0)
        for u, f, c, e in zip(uniq.tolist(), first.tolist(), counts.tolist(), ended.tolist()):
            ep = self.episodes.setdefault((u % self.B, u // self.B), [f, 0, False])
            ep[0], ep[1], ep[2] = min(ep[0], f), ep[1] + c, ep[2] or e

    def _selected(self) -> list[tuple[int, int]] | None:
        order = sorted(self.episodes, key=lambda sk: (self.episodes[sk][0], sk[0]))
        total, chosen = 0, []
        for sk in order:
            start, length, complete = self.episodes[sk]
            if not complete:
                return None
            chosen.append(sk)
            total += length
            if total >= self.n:
                return chosen
        return None

    def ready(self) -> bool:
        return self._selected() is not None

    def result(self) -> dict[str, np.ndarray]:
        chosen = self._selected()
        assert chosen is not None
        rows = {name: np.concatenate([r[name] for r in self.rows]) for name in self.rows[0]}
        chosen_keys = np.array([k * self.B + s for s, k in chosen], np.int64)
        by_key = np.argsort(chosen_keys)
        row_keys = rows["_k"] * self.B + rows["_slot"]
        pos = np.clip(np.searchsorted(chosen_keys[by_key], row_keys), 0, len(chosen) - 1)
        mine = chosen_keys[by_key][pos] == row_keys
        ids = by_key[pos]  # index of the row's episode in start order
        order = np.lexsort((rows["_step"][mine], ids[mine]))
        out = {name: value[mine][order] for name, value in rows.items() if not name.startswith("_")}
        out["episode_id"] = ids[mine][order].astype(np.int32)
        return out
