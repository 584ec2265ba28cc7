"""A sweep: many IRL learners (algorithm x seed) in one compiled program, vmapped and sharded.

MM, FILTER and GUITAR differ only in the solver's reset distribution, so each learner (a
*member*) carries its distribution as data: a reset buffer padded to the sweep's largest (with its
valid count) and alpha, next to its IRLState. `step` builds a member's IRL step from those arrays
inside the traced function and vmaps it over the members; one compiled program runs any mix.

    members = gj.irl.sweep.grid({"mm": (None, 0.0), "guitar": (offline_buffer, cfg.alpha)},
                                jax.random.split(key, 5))          # 2 algorithms x 5 seeds
    sweep = gj.irl.make_sweep(cfg, env, expert, members.resets, members.alphas)
    states = gj.irl.init_sharded(sweep, members.keys)           # sweep axis over jax.devices()
    step = gj.irl.jit_sharded(sweep.step)                       # jax.jit, outputs kept in that layout
    states, metrics = step(states)                              # metrics [10]; members.labels names them

A member equals the same (reset distribution, seed) run alone by `irl.make` (vmapped over seeds,
auto_reset "chunks"), up to float32 reassociation (tests/test_sweep.py). A member without a
buffer (MM) resets into a one-row placeholder with alpha 0: `use` is never true, so its resets are
the start draws that `make(..., resets=None)` makes, from the same keys.

Without a generative model (reset_mode bc_rollin) the members' distributions are `resets.Rollin`
pools instead: the BC policy's params and its action rule (sample or mode) are the member's data
(GUITAR rolls in BC(pi_E + pi_B), FILTER BC(pi_E)), each member redraws its pool every iteration,
and an MM member rolls in the first member's policy with alpha 0 (never used). A sweep holds fixed
buffers or roll-ins, not both.

Several hosts: call `jax.distributed.initialize()` first on every host (it takes the coordinator
address, process count and id, or reads them from the cluster's environment), then run the same
program everywhere. `jax.devices()` is then every host's devices, `init_sharded` (a jit with
out_shardings) gives each host the rows of its own devices without any host holding the whole
sweep, and the jitted step runs unchanged (`jit_sharded` keeps its outputs in that layout); read metrics with
`jax.experimental.multihost_utils.process_allgather`. `shard_sweep` (device_put) suits one host only.
"""

import dataclasses
from typing import Callable, NamedTuple

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from guitar_jax.irl import loop
from guitar_jax.resets import ResetBuffer, Rollin

AXIS = "sweep"


@flax.struct.dataclass
class SweepState:
    """irl: IRLState with leaves [M, ...]; resets: ResetBuffer [M, N, ...] (n [M]); alpha: [M];
    rollin: the members' BC roll-in policy params [M, ...] (None for fixed buffers; `resets` is
    then a start placeholder per member, each step draws the pool); rollin_mode: [M] bool, whether
    a member's roll-in acts by the policy's mode (else its samples), None for fixed buffers."""

    irl: loop.IRLState
    resets: ResetBuffer
    alpha: jax.Array
    rollin: object = None
    rollin_mode: jax.Array = None

    @property
    def env_steps(self) -> jax.Array:
        return self.irl.env_steps


class Sweep(NamedTuple):
    """init(keys [M]) -> SweepState; step(states) -> (states, metrics [M]); policy(states) ->
    PolicyParams [M]. Pure: jit them, vmap them further, scan them. `members` = M."""

    init: Callable
    step: Callable
    policy: Callable
    network: object
    members: int
    env_steps_per_iteration: int
    iterations: int


class Members(NamedTuple):
    """A grid of members: labels [(algorithm, seed index)], resets, alphas and keys [M]."""

    labels: list
    resets: list
    alphas: list
    keys: jax.Array


def grid(distributions: dict, keys: jax.Array) -> Members:
    """Every (algorithm, seed) pair, algorithm-major: `distributions` maps a name to
    (ResetBuffer | None, alpha); every algorithm's seed i gets keys[i] (as `run.py` gives seed i)."""
    labels = [(name, i) for name in distributions for i in range(keys.shape[0])]
    return Members(labels=labels, resets=[distributions[name][0] for name, _ in labels],
                   alphas=[distributions[name][1] for name, _ in labels],
                   keys=jnp.concatenate([keys] * len(distributions)))


def start_placeholder(env) -> ResetBuffer:
    """One start state of `env`: the buffer of a member that resets to start states (alpha 0)."""
    qpos, qvel, goal = env.sample_start(jax.random.key(0))
    return ResetBuffer.create(env, np.asarray(qpos)[None], np.asarray(qvel)[None], goal=np.asarray(goal)[None])


def sweep_config(cfg):
    """cfg for vmapped members: auto_reset "auto" made "chunks" (under vmap a lax.cond runs both
    branches and the pool would redraw on every step; irl.loop.auto_reset_mode)."""
    return dataclasses.replace(cfg, auto_reset="chunks") if cfg.auto_reset == "auto" else cfg


def _check_members(reset_buffers: list, alphas: list) -> Rollin | None:
    """Raises ValueError on a bad member list; returns the first Rollin (the roll-in sweeps' shapes)."""
    if not reset_buffers or len(reset_buffers) != len(alphas):
        raise ValueError(f"a sweep needs one alpha per reset buffer and at least one member; got "
                         f"{len(reset_buffers)} buffers and {len(alphas)} alphas")
    for i, (buf, alpha) in enumerate(zip(reset_buffers, alphas)):
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"member {i}: alpha must lie in [0, 1], got {alpha}")
        if buf is None and alpha > 0:
            raise ValueError(f"member {i}: alpha={alpha} needs a reset buffer; pass one or alpha=0")
    rollins = [b for b in reset_buffers if isinstance(b, Rollin)]
    if not rollins:
        return None
    if any(isinstance(b, ResetBuffer) for b in reset_buffers):
        raise ValueError("a sweep holds fixed reset buffers or BC roll-in pools (resets.Rollin), not both: "
                         "run the two kinds as two sweeps")
    first = rollins[0]
    for r in rollins[1:]:
        same = (r.env is first.env and r.network == first.network and r.size == first.size
                and r.terminations == first.terminations)
        if not same or jax.tree.structure(r.params) != jax.tree.structure(first.params):
            raise ValueError("the roll-in members of a sweep must share the env, the BC network's sizes, the pool size "
                             "and terminations (only the BC params and the actions, sample or mode, may differ)")
    return first


def make_sweep(cfg, env, expert, reset_buffers: list, alphas: list) -> Sweep:
    """M learners of `cfg` on `env`: member i resets from reset_buffers[i] (None = start states)
    with probability alphas[i]. Seeds are the keys given to `init`."""
    rollin = _check_members(reset_buffers, alphas)
    cfg = sweep_config(cfg)
    placeholder = start_placeholder(env)
    fixed = [placeholder if b is None or isinstance(b, Rollin) else b for b in reset_buffers]
    stacked = ResetBuffer.stack(fixed)
    alpha = jnp.asarray([a if b is not None else 0.0 for b, a in zip(reset_buffers, alphas)], jnp.float32)
    own = [b if isinstance(b, Rollin) else rollin for b in reset_buffers]  # an MM member: the first's (unused)
    bc_params = None if rollin is None else jax.tree.map(lambda *xs: jnp.stack(xs), *[r.params for r in own])
    bc_mode = None if rollin is None else jnp.asarray([r.by_mode for r in own], bool)
    template = loop.make(cfg, env, expert)  # sizes and the network: they do not depend on the resets
    members = len(reset_buffers)

    def member(resets: ResetBuffer, alpha: jax.Array, params, mode) -> loop.IRL:
        if rollin is not None:
            resets = dataclasses.replace(rollin, params=params, actions=mode)
        return loop.make(cfg, env, expert, resets=resets, alpha=alpha)

    def init(keys: jax.Array) -> SweepState:
        if keys.shape[0] != members:
            raise ValueError(f"init takes one key per member: {members}, got {keys.shape[0]}")
        irl = jax.vmap(lambda k, r, a, p, m: member(r, a, p, m).init(k))(keys, stacked, alpha, bc_params, bc_mode)
        return SweepState(irl=irl, resets=stacked, alpha=alpha, rollin=bc_params, rollin_mode=bc_mode)

    def step_one(state: SweepState) -> tuple[SweepState, dict]:
        irl, metrics = member(state.resets, state.alpha, state.rollin, state.rollin_mode).step(state.irl)
        return state.replace(irl=irl), metrics

    return Sweep(init=init, step=jax.vmap(step_one), policy=jax.vmap(lambda s: template.policy(s.irl)),
                 network=template.network, members=members,
                 env_steps_per_iteration=template.env_steps_per_iteration, iterations=template.iterations)


def sweep_sharding(devices=None) -> NamedSharding:
    """The members' leading axis split over `devices` (default: every visible device, on every host)."""
    devices = jax.devices() if devices is None else list(devices)
    return NamedSharding(Mesh(np.asarray(devices), (AXIS,)), PartitionSpec(AXIS))


def _check_divides(members: int, sharding: NamedSharding) -> None:
    count = sharding.mesh.size
    if members % count:
        raise ValueError(f"{members} sweep members cannot be split evenly over {count} devices; "
                         f"use a multiple of {count} members or pass fewer devices")


def init_sharded(sweep: Sweep, keys: jax.Array, devices=None) -> SweepState:
    """sweep.init(keys), its states born sharded over `devices` (the path for several hosts)."""
    sharding = sweep_sharding(devices)
    _check_divides(sweep.members, sharding)
    return jax.jit(sweep.init, out_shardings=sharding)(keys)


def jit_sharded(fn: Callable, devices=None, metrics_axis: int = 0, **jit_kw) -> Callable:
    """jax.jit(fn) for fn(states) -> (states, metrics) of a sweep laid out by init_sharded over
    `devices`, its outputs pinned to that layout: states split along M, metrics along their axis
    `metrics_axis` (0 for sweep.step's [M]; 1 for a scan of it, [steps, M]). Unpinned, XLA
    replicates the outputs it can (constants, empty arrays), and the next call, handed those
    shardings, compiles the step a second time (seen on 2 devices: 45 s, then 53 s)."""
    sharding = sweep_sharding(devices)
    metrics = NamedSharding(sharding.mesh, PartitionSpec(*([None] * metrics_axis), AXIS))
    return jax.jit(fn, out_shardings=(sharding, metrics), **jit_kw)


def shard_sweep(states, devices=None):
    """Any pytree of [M, ...] leaves (states) put on `devices` split along M (one host)."""
    sharding = sweep_sharding(devices)
    _check_divides(jax.tree.leaves(states)[0].shape[0], sharding)
    return jax.device_put(states, sharding)
