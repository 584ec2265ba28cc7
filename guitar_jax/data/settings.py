"""The paper's dataset settings (appendix E) as data, and `get_dataset` with an on-disk cache.

Each setting says which env the data is recorded on, which shipped policy rolls it out, how many
transitions and with what tremble. `get_dataset(name)` resolves the name to its setting and hands it
to `collection.collect_settings`, which generates the dataset deterministically from the shipped
policy the first time and loads it from `guitar_jax.paths.cache_dir()` afterwards.

Shipped expert names are the env they were trained on (`guitar_jax/experts/params/<env>.msgpack`):
pi_E of the default morphology is "ant"/"humanoid"/"hopper", pi* of the learner's morphology is
"ant_long_legs"/"humanoid_long_thigh", the maze experts are "antmaze_block_expert" (expert's map),
"antmaze_block" (learner's map, pi*) and "antmaze_umaze".
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from guitar_jax.data.collection import collect_settings
from guitar_jax.data.format import Dataset


@dataclasses.dataclass(frozen=True)
class DatasetSetting:
    """One dataset of the paper.

    Attributes:
      name: registry name, e.g. "ant_finite_offline".
      learner_env: the env the learner is trained in, the setting this data belongs to.
      role: "expert" (discriminator data, FILTER resets) or "offline" (GUITAR resets, BC(pi_E + pi_B)).
      env: the env the data is recorded on.
      policy: shipped policy that rolls it out.
      n: transitions to collect (whole episodes, so a few more may come).
      tremble: probability of replacing an action with a uniform random one.
      take: keep only the first `take` transitions (finite-expert settings); None keeps all.
      max_t: cut each episode after this many steps (time-constraint maze); None: no cut.
      seed: collection seed.
      deterministic: act with the policy's mode; False samples its actions (the maze settings).
      num_envs: parallel envs; part of the setting because the data depends on it.
      note: where the numbers come from.
    """

    name: str
    learner_env: str
    role: str
    env: str
    policy: str
    n: int
    tremble: float = 0.0
    take: int | None = None
    max_t: int | None = None
    seed: int = 0
    num_envs: int = 100
    deterministic: bool = True
    note: str = ""

    def __post_init__(self):
        if self.role not in ("expert", "offline"):
            raise ValueError(f"setting {self.name}: role {self.role!r} must be 'expert' or 'offline'")
        if self.take is not None and self.take > self.n:
            raise ValueError(f"setting {self.name}: take={self.take} exceeds n={self.n}")


_SETTINGS = (
    # The small CPU task (tests, quick demo): not from the paper; its expert trains in a minute.
    DatasetSetting("pointmass_expert", "pointmass", "expert", "pointmass", "pointmass", n=10_000, seed=0,
                   num_envs=50, note="CPU test task: 100 episodes of the shipped pointmass expert"),
    DatasetSetting("pointmass_offline", "pointmass", "offline", "pointmass", "pointmass", n=10_000,
                   tremble=0.25, seed=1, num_envs=50, note="CPU test task: the expert with tremble 0.25"),
    # Finite-data MuJoCo setting (no generative model: resets by BC roll-in). Expert: the first
    # pairs of an expert roll-out ("less than one full episode"); offline: the expert with tremble.
    DatasetSetting("ant_finite_expert", "ant", "expert", "ant", "ant", n=50, take=50, seed=0, num_envs=1,
                   note="appendix E: 50 expert (s, a) pairs for Ant"),
    DatasetSetting("ant_finite_offline", "ant", "offline", "ant", "ant", n=25_000, tremble=0.25, seed=1,
                   num_envs=25, note="appendix E: tremble 0.25 for Ant; 25k transitions as in the public configs"),
    DatasetSetting("humanoid_finite_expert", "humanoid", "expert", "humanoid", "humanoid", n=100, take=100, seed=0,
                   num_envs=1, note="appendix E: 100 expert (s, a) pairs for Humanoid"),
    # Humanoid tremble: the paper (appendix E) states 0.05 for Hopper and Humanoid and 0.25 for Ant,
    # a per-env choice made in the text that reports the results; the public configs' 0.25 is the
    # Ant value and reads as a default carried over. We follow the paper; the public code's value
    # is kept as the separate setting "humanoid_finite_offline_p025".
    DatasetSetting("humanoid_finite_offline", "humanoid", "offline", "humanoid", "humanoid", n=25_000,
                   tremble=0.05, seed=1, num_envs=25, note="appendix E: tremble 0.05 for Humanoid"),
    DatasetSetting("humanoid_finite_offline_p025", "humanoid", "offline", "humanoid", "humanoid", n=25_000,
                   tremble=0.25, seed=1, num_envs=25, note="public code's tremble 0.25 for Humanoid"),
    DatasetSetting("hopper_finite_expert", "hopper", "expert", "hopper", "hopper", n=600, take=600, seed=0,
                   num_envs=1, note="appendix E: 600 expert (s, a) pairs for Hopper"),
    DatasetSetting("hopper_finite_offline", "hopper", "offline", "hopper", "hopper", n=25_000, tremble=0.05,
                   seed=1, num_envs=25, note="appendix E: tremble 0.05 for Hopper; 25k transitions as for Ant"),
    # Dynamics (morphology) setting: expert on the default body, offline from pi* on the learner's.
    DatasetSetting("ant_long_legs_expert", "ant_long_legs", "expert", "ant", "ant", n=100_000, seed=0,
                   note="appendix E: 100k expert (s, a) on the default Ant"),
    DatasetSetting("ant_long_legs_offline", "ant_long_legs", "offline", "ant_long_legs", "ant_long_legs",
                   n=100_000, seed=1, note="appendix E: 100k (s, a) from pi* on the modified Ant"),
    DatasetSetting("humanoid_long_thigh_expert", "humanoid_long_thigh", "expert", "humanoid", "humanoid",
                   n=100_000, seed=0, note="appendix E: 100k expert (s, a) on the default Humanoid"),
    DatasetSetting("humanoid_long_thigh_offline", "humanoid_long_thigh", "offline", "humanoid_long_thigh",
                   "humanoid_long_thigh", n=100_000, seed=1,
                   note="appendix E: 100k (s, a) from pi* on the modified Humanoid"),
    # Maze, block obstruction: expert on its own map, offline from pi* on the learner's map.
    # The maze policies act with sampled actions: that is how PPO trained them, and their mode
    # reaches the goal less often (umaze expert 72% of 64 episodes against 95% sampled, block
    # expert 94% against 100%; H200, 2026-12-22, provenance eval_success / eval_success_sampled).
    DatasetSetting("antmaze_block_expert", "antmaze_block", "expert", "antmaze_block_expert",
                   "antmaze_block_expert", n=100_000, seed=0, num_envs=128, deterministic=False,
                   note="appendix E: 100k (s, a) of the TD3+BC expert on the expert's map"),
    DatasetSetting("antmaze_block_offline", "antmaze_block", "offline", "antmaze_block", "antmaze_block",
                   n=100_000, seed=1, num_envs=128, deterministic=False,
                   note="appendix E: 100k (s, a) of pi* trained on the learner's map"),
    # Maze, time constraint: the umaze expert; offline = its roll-outs cut at T=50 (first hallway).
    # The offline data is recorded on "antmaze_time", which is the U-maze model itself (same
    # fingerprint) with 50-step episodes: the env resets right at the cut instead of running 650
    # steps that a host-side cut would throw away, and the data names the learner's env. max_t=50
    # keeps the cut explicit should that env's episode length ever change.
    DatasetSetting("antmaze_time_expert", "antmaze_time", "expert", "antmaze_umaze", "antmaze_umaze",
                   n=100_000, seed=0, num_envs=128, deterministic=False,
                   note="appendix E: 100k (s, a) of the umaze expert"),
    DatasetSetting("antmaze_time_offline", "antmaze_time", "offline", "antmaze_time", "antmaze_umaze",
                   n=100_000, max_t=50, seed=1, num_envs=200, deterministic=False,
                   note="appendix E: the same expert's roll-outs stopped at the T=50 constraint"),
)
SETTINGS: dict[str, DatasetSetting] = {s.name: s for s in _SETTINGS}


def get_setting(name: str) -> DatasetSetting:
    """The setting of that name; unknown names raise a ValueError listing the valid ones."""
    try:
        return SETTINGS[name]
    except KeyError:
        raise ValueError(f"unknown dataset setting {name!r}; valid settings: {', '.join(SETTINGS)}") from None


def settings_for(learner_env: str) -> dict[str, DatasetSetting]:
    """{"expert": ..., "offline": ...} of the setting whose learner trains in `learner_env`."""
    found = {s.role: s for s in _SETTINGS if s.learner_env == learner_env and not s.name.endswith("_p025")}
    if not found:
        envs = sorted({s.learner_env for s in _SETTINGS})
        raise ValueError(f"no dataset setting has learner env {learner_env!r}; those with data: {', '.join(envs)}")
    return found


def get_datasets(names, *, cache_root: str | Path | None = None, regenerate: bool = False) -> list[Dataset]:
    """The datasets of paper settings, in the order named: each loaded from the cache, or generated
    and cached on first use (`collection.collect_settings`).

    Args:
      names: keys of `SETTINGS`.
      cache_root: folder of the cache (default `guitar_jax.paths.cache_dir()`, which honours
        GUITAR_JAX_CACHE); files go under `<root>/datasets/`.
      regenerate: collect again even where a cached file exists.

    Raises:
      ValueError: unknown setting (lists the valid ones).
      FileNotFoundError: a setting's policy is not shipped (lists the shipped ones), before any collecting.
    """
    return collect_settings([get_setting(name) for name in names], cache_root=cache_root, regenerate=regenerate)


def get_dataset(name: str, *, cache_root: str | Path | None = None, regenerate: bool = False) -> Dataset:
    """The dataset of one paper setting (see `get_datasets`)."""
    return get_datasets([name], cache_root=cache_root, regenerate=regenerate)[0]
