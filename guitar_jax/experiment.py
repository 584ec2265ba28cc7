"""From a Config to the pieces of a run: env, datasets, reset distribution, algorithm, references."""

import dataclasses
import logging
import time

import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax import resets as resets_lib
from guitar_jax.agents import bc, td3bc
from guitar_jax.config import Config, ConfigError
from guitar_jax.data import load_named_policy
from guitar_jax.data.settings import get_datasets
from guitar_jax.envs import make_env
from guitar_jax.evaluate import make_joint_evaluator
from guitar_jax.score_format import stat_decimals

log = logging.getLogger(__name__)


@dataclasses.dataclass
class Experiment:
    """cfg; env: the learner's MjxEnv; expert / offline: Datasets (offline None when unused);
    resets: the solver's ResetBuffer, a resets.Rollin (BC roll-in pool), or None (start states)."""

    cfg: Config
    env: object
    expert: object
    offline: object
    resets: object


def load_data(cfg: Config):
    needs_offline = cfg.reset in ("offline", "mix") or cfg.algo == "bc_mix"
    names = [cfg.expert_data] + ([cfg.offline_data] if needs_offline else [])
    # One call for both: every setting's policy is loaded (once) before either set is collected.
    datasets = get_datasets(names)
    return datasets[0], (datasets[1] if needs_offline else None)


def bc_policy(cfg: Config, datasets, key):
    """BC on the union of the datasets' (s, a): (network, params). cfg.bc.method "likelihood":
    maximum likelihood of the tanh-Gaussian; "td3bc": TD3+BC (cfg.td3bc) with the Q term zeroed
    for cfg.bc.steps steps, the paper's maze BC."""
    return _clone(cfg, datasets, key, td3bc.behaviour_clone, bc.train)


def bc_policies(cfg: Config, datasets, keys):
    """`bc_policy` for every key of keys [S] in one vmapped program: (network, params with a
    leading seed axis), seed s as `bc_policy(cfg, datasets, keys[s])` up to float32 rounding."""
    return _clone(cfg, datasets, keys, td3bc.behaviour_clone_seeds, bc.train_seeds)


def _clone(cfg: Config, datasets, key, td3bc_trainer, bc_trainer):
    """The datasets joined in the form cfg.bc.method's trainer takes, trained with key (or keys)."""
    if cfg.bc.method == "td3bc":
        data = jax.tree.map(lambda *x: jnp.concatenate(x), *[d.transitions() for d in datasets])
        network, params, _ = td3bc_trainer(cfg.td3bc, data, key, cfg.bc.steps)
        return network, params
    obs = np.concatenate([d.obs for d in datasets])
    act = np.concatenate([d.action for d in datasets])
    network, params, _ = bc_trainer(cfg.bc, obs, act, key)
    return network, params


def reset_sources(cfg: Config, expert, offline) -> list:
    """The datasets cfg.reset draws from (a BC roll-in policy is fitted to their union)."""
    return {"expert": [expert], "offline": [offline], "mix": [expert, offline]}[cfg.reset]


def build_resets(cfg: Config, env, expert, offline, key):
    """The solver's reset distribution of cfg.reset / cfg.reset_mode (None for start states)."""
    if cfg.reset == "start":
        return None
    sources = reset_sources(cfg, expert, offline)
    if cfg.reset_mode == "bc_rollin":
        network, params = bc_policy(cfg, sources, key)
        # A pool the IRL loop redraws every outer iteration (see resets.Rollin).
        return resets_lib.Rollin(env, network, params, cfg.rollin_states, terminations=cfg.learner_terminations,
                                 actions=cfg.rollin_actions)
    if cfg.reset in ("expert", "mix") and not resets_lib.same_body(expert, env):
        raise ConfigError(
            f"{cfg.algo.upper()} resets to expert states, but the expert data '{cfg.expert_data}' was recorded on "
            f"'{expert.meta.env}' (model {expert.meta.fingerprint}), whose body differs from the learner's "
            f"'{env.name}' (model {env.fingerprint}): expert states cannot be reset into another body. "
            f"Use --algo guitar (offline states of a realizable policy on '{env.name}'), --algo mm, or "
            f"--set reset_mode=bc_rollin.")
    buffers = [_dataset_resets(d, env) for d in sources]
    out = buffers[0]
    for b in buffers[1:]:
        out = out.concat(b)
    return out


def _dataset_resets(dataset, env):
    """A dataset's states as resets for env; states of env's body among other walls lose those inside
    env's walls (FILTER on antmaze_block: expert states of the top hallway, a wall there)."""
    if dataset.meta.fingerprint == env.fingerprint:
        return resets_lib.from_dataset(dataset, env)
    t0 = time.time()
    buffer = resets_lib.from_dataset_among_walls(dataset, env)
    log.info("reset distribution: %s of the %s states of %s (recorded on %s, other walls); %s dropped: inside a "
             "wall of %s (%.0f s)", f"{buffer.size:,}", f"{len(dataset.qpos):,}", dataset.meta.extra.get("setting", "the data"),
             dataset.meta.env, f"{buffer.dropped:,}", env.name, time.time() - t0)
    return buffer


def setup(cfg: Config, key) -> Experiment:
    env = make_env(cfg.env)
    expert, offline = load_data(cfg)
    resets = None if cfg.algo in ("bc", "bc_mix") else build_resets(cfg, env, expert, offline, key)
    return Experiment(cfg, env, expert, offline, resets)


def reference_policies(cfg: Config, env) -> list:
    """(label, policy name, network, params) of the expert and pi* named by cfg that can act on
    `env`: a policy that is not shipped, or whose network takes another observation size than
    env's, is left out."""
    out = []
    for label, name in (("expert", cfg.expert_policy), ("pi*", cfg.realizable_policy)):
        try:
            policy = load_named_policy(name) if name else None
        except FileNotFoundError:
            policy = None
        if policy is not None and policy.network.obs_size == env.observation_size:
            out.append((label, name, policy.network, policy.params))
    return out


def reference_returns(exp: Experiment, key, with_bc: bool = True) -> dict:
    """Ground-truth returns on the learner env of the expert, pi*, BC(pi_E) and a random policy.

    The expert is evaluated on the learner's env (where its morphology differs this shows what
    misspecification costs it); a reference whose policy is not shipped is None.
    """
    cfg, env = exp.cfg, exp.env
    log.info("reference returns on %s: random, expert and pi* policies (%d episodes each)%s ...", cfg.env,
             cfg.reference_episodes, " and a BC fit" if with_bc else "")
    t0 = time.time()
    keys = jax.random.split(key, 4)
    out = {"random": None, "expert": None, "pi*": None}
    # (label, network, params, key) of each policy evaluated; one program evaluates them side by side.
    named = {label: (network, params) for label, _, network, params in reference_policies(cfg, env)}
    policies = [("random", None, None, keys[0])]
    policies += [(label, *named[label], k) for label, k in (("expert", keys[1]), ("pi*", keys[2])) if label in named]
    if with_bc:
        network, params = bc_policy(cfg, [exp.expert], keys[3])
        policies.append(("bc", network, params, keys[3]))
    evaluate = make_joint_evaluator(env, tuple(p[1] for p in policies), cfg.reference_episodes)
    figures = evaluate(tuple(p[2] for p in policies), jnp.stack([p[3] for p in policies]))
    out.update({p[0]: float(f["eval/return"]) for p, f in zip(policies, figures)})
    dec = stat_decimals(out.values())  # the maze's success rates and metres keep their decimals
    shown = ", ".join(f"{k} {'n/a' if v is None else f'{v:.{dec}f}'}" for k, v in out.items())
    log.info("reference returns: %s (%.0f s)", shown, time.time() - t0)
    return out
