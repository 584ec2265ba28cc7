"""SAC gradient steps/s at batch 256 for Ant-sized nets, against the matmul roofline and Brax.

    python benchmarks/sac_update.py [--threads 2] [--rounds 5] [--grad-steps 64]

Measures in one process, interleaved round by round (the 2-core machine is shared, so each
figure is the best of its rounds):
  * the float32 matmul rate of XLA on this machine (2048^3: the better of this process, where
    guitar_jax has turned YNNPACK's dots off, and a fresh process with YNNPACK; and a chain of [256,256]x[256,256]
    products inside a lax.scan, the shape of the hidden layers of one update);
  * guitar_jax SAC: `Learning.update`, `grad_steps` gradient steps in one lax.scan, sampling its
    minibatches from a device replay buffer of 1e5 Ant-sized transitions, state donated; once
    with the paper's optimistic Adam (the default) and once with plain Adam at a constant lr, the
    optimiser of Brax's SAC (optimistic Adam's extra elementwise passes cost ~10% on 2 cores);
    and once in SB3's order (actor_uses_updated_critic=True: the actor's gradient waits for the
    critic update, where by default, as in Brax, the two are independent);
  * Brax SAC (brax.training.agents.sac losses, networks and replay buffer), the body of its
    `training_step` without the env: sample grad_steps * 256 transitions, then a lax.scan of its
    `sgd_step` (alpha, critic and actor updates and the target update), state donated.
FLOPs of one update are counted two ways: matmul FLOPs worked out from the layer sizes, and
XLA's cost analysis of the compiled loop body. Prints one JSON line and a markdown row, and
writes benchmarks/results/sac_update.json.
"""

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import optax

from guitar_jax.agents import replay as replay_lib
from guitar_jax.agents import sac
from guitar_jax.types import Transition

try:
    from benchmarks.common import pin_cpus, ynnpack_matmul_gflops
except ImportError:  # run as a script
    from common import pin_cpus, ynnpack_matmul_gflops


def parse(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--threads", type=int, default=2, help="CPU cores XLA may use (taskset affinity)")
    p.add_argument("--rounds", type=int, default=5, help="interleaved timing rounds; best round counts")
    p.add_argument("--grad-steps", type=int, default=64, help="gradient steps per timed call (one lax.scan)")
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--obs", type=int, default=27, help="Ant: 27")
    p.add_argument("--act", type=int, default=8, help="Ant: 8")
    p.add_argument("--hidden", type=int, default=256, help="width of the 2 hidden layers")
    p.add_argument("--gsde", action="store_true", help="our update with gSDE's policy (the paper's setting)")
    p.add_argument("--out", default=str(Path(__file__).parent / "results" / "sac_update.json"))
    return p.parse_args(argv)


BUFFER = 100_000


def mlp_macs(sizes):
    return sum(a * b for a, b in zip(sizes[:-1], sizes[1:]))


def analytic_flops(obs, act, hidden, batch, policy_forwards, split_critic_input=False):
    """Matmul FLOPs of one SAC update (2 critics): forwards cost 1, backward with weight grads 2,
    backward to the input only (actor through the critics) 1. split_critic_input: the critic's
    first layer takes obs and action apart (ours, nets.ConcatDense), so dQ/da skips the obs rows."""
    p = mlp_macs([obs, hidden, hidden, 2 * act])
    q = mlp_macs([obs + act, hidden, hidden, 1])
    q_input_backward = q - obs * hidden if split_critic_input else q
    critic = p + 2 * q + 2 * q * 3  # pi(s'), target Q(s', a'), Q(s, a) forward + backward
    actor = 3 * p + 2 * q + 2 * q_input_backward  # pi(s) fwd + bwd, Q(s, pi(s)) fwd + input bwd
    extra = (policy_forwards - 2) * p  # Brax's temperature loss runs pi(s) a third time
    return 2 * batch * (critic + actor + extra)


def time_once(fn, state):
    """Runs fn once (state donated) and returns (seconds, new state)."""
    t = time.perf_counter()
    state = fn(state)
    jax.block_until_ready(state)
    return time.perf_counter() - t, state


def fake_data(key, n, obs, act):
    k = jax.random.split(key, 4)
    return Transition(
        obs=jax.random.normal(k[0], (n, obs)),
        action=jax.random.uniform(k[1], (n, act), minval=-1.0, maxval=1.0),
        reward=jax.random.normal(k[2], (n,)),
        discount=jnp.ones((n,)),
        next_obs=jax.random.normal(k[3], (n, obs)),
        truncation=jnp.zeros((n,)),
    )


def flops_of(compiled):
    cost = compiled.cost_analysis()
    if isinstance(cost, list):
        cost = cost[0]
    return float(cost.get("flops", float("nan"))) if cost else float("nan")


# --- guitar_jax -------------------------------------------------------------------------------
def make_ours(args, data, optimistic: bool = True, actor_uses_updated_critic: bool = False):
    """optimistic=True: the paper's optimistic Adam with the linear schedule (the package default);
    False: plain Adam at a constant lr, the optimiser Brax's SAC uses (the like-for-like figure).
    actor_uses_updated_critic=True: SB3's order (the actor waits for the critic update)."""
    cfg = sac.SACConfig(batch_size=args.batch, grad_steps=args.grad_steps, hidden=(args.hidden,) * 2,
                        optimistic=optimistic, lr_schedule="linear" if optimistic else "constant", gsde=args.gsde,
                        actor_uses_updated_critic=actor_uses_updated_critic)
    learning = sac.make_learning(cfg, args.obs, args.act, None, decay_steps=10**7)
    buf = replay_lib.init(BUFFER, args.obs, args.act).replace(data=data, size=jnp.int32(BUFFER))
    learner = jax.jit(learning.init)(jax.random.key(0))

    def run(carry):
        learner, key = carry
        key, k = jax.random.split(key)
        learner, metrics = learning.update(learner, buf, None, k)
        return learner, key

    fn = jax.jit(run, donate_argnums=0)
    compiled = fn.lower((learner, jax.random.key(1))).compile()
    # XLA's cost analysis counts a while-loop body once: that is sac.scan_unroll(cfg, obs) gradient steps.
    return fn, (learner, jax.random.key(1)), flops_of(compiled) / sac.scan_unroll(cfg, args.obs)


# --- Brax -------------------------------------------------------------------------------------
def make_brax(args, data):
    from brax.training import gradients, replay_buffers
    from brax.training import types as btypes
    from brax.training.acme import running_statistics
    from brax.training.agents.sac import losses as sac_losses
    from brax.training.agents.sac import networks as sac_networks

    obs, act = args.obs, args.act
    nets = sac_networks.make_sac_networks(
        obs, act, preprocess_observations_fn=running_statistics.normalize, hidden_layer_sizes=(args.hidden,) * 2
    )
    lr = 7.3e-4
    alpha_opt, pi_opt, q_opt = optax.adam(3e-4), optax.adam(lr), optax.adam(lr)
    alpha_loss, critic_loss, actor_loss = sac_losses.make_losses(nets, reward_scaling=1.0, discounting=0.98, action_size=act)
    alpha_update = gradients.gradient_update_fn(alpha_loss, alpha_opt, pmap_axis_name=None)
    critic_update = gradients.gradient_update_fn(critic_loss, q_opt, pmap_axis_name=None)
    actor_update = gradients.gradient_update_fn(actor_loss, pi_opt, pmap_axis_name=None)
    tau = 0.02

    dummy = btypes.Transition(
        observation=jnp.zeros((obs,)), action=jnp.zeros((act,)), reward=0.0, discount=0.0,
        next_observation=jnp.zeros((obs,)), extras={"state_extras": {"truncation": 0.0}, "policy_extras": {}},
    )
    buffer = replay_buffers.UniformSamplingQueue(
        max_replay_size=BUFFER, dummy_data_sample=dummy, sample_batch_size=args.batch * args.grad_steps
    )
    k_pi, k_q, k_buf = jax.random.split(jax.random.key(0), 3)
    buf_state = buffer.init(k_buf)
    full = btypes.Transition(
        observation=data.obs, action=data.action, reward=data.reward, discount=data.discount,
        next_observation=data.next_obs, extras={"state_extras": {"truncation": data.truncation}, "policy_extras": {}},
    )
    buf_state = jax.jit(buffer.insert)(buf_state, full)
    pi_params = nets.policy_network.init(k_pi)
    q_params = nets.q_network.init(k_q)
    normalizer = running_statistics.init_state(jax.ShapeDtypeStruct((obs,), jnp.float32))
    log_alpha = jnp.asarray(0.0)
    train = dict(
        pi=pi_params, pi_opt=pi_opt.init(pi_params), q=q_params, q_opt=q_opt.init(q_params),
        target_q=jax.tree_util.tree_map(jnp.copy, q_params), alpha=log_alpha, alpha_opt=alpha_opt.init(log_alpha),
    )

    def sgd_step(carry, transitions):
        ts, key = carry
        key, k_alpha, k_critic, k_actor = jax.random.split(key, 4)
        a_loss, alpha_params, alpha_opt_state = alpha_update(
            ts["alpha"], ts["pi"], normalizer, transitions, k_alpha, optimizer_state=ts["alpha_opt"]
        )
        alpha = jnp.exp(ts["alpha"])
        c_loss, q_new, q_opt_state = critic_update(
            ts["q"], ts["pi"], normalizer, ts["target_q"], alpha, transitions, k_critic, optimizer_state=ts["q_opt"]
        )
        p_loss, pi_new, pi_opt_state = actor_update(
            ts["pi"], normalizer, ts["q"], alpha, transitions, k_actor, optimizer_state=ts["pi_opt"]
        )
        target = jax.tree_util.tree_map(lambda x, y: x * (1 - tau) + y * tau, ts["target_q"], q_new)
        ts = dict(pi=pi_new, pi_opt=pi_opt_state, q=q_new, q_opt=q_opt_state, target_q=target,
                  alpha=alpha_params, alpha_opt=alpha_opt_state)
        return (ts, key), (c_loss, p_loss, a_loss)

    def run(carry):
        ts, buf_state, key = carry
        key, k = jax.random.split(key)
        buf_state, transitions = buffer.sample(buf_state)
        transitions = jax.tree_util.tree_map(lambda x: x.reshape((args.grad_steps, -1) + x.shape[1:]), transitions)
        (ts, _), _ = jax.lax.scan(sgd_step, (ts, k), transitions)
        return ts, buf_state, key

    fn = jax.jit(run, donate_argnums=0)
    carry = (train, buf_state, jax.random.key(1))
    compiled = fn.lower(carry).compile()
    return fn, carry, flops_of(compiled)


# --- matmul roofline --------------------------------------------------------------------------
def make_matmul(n):
    a = jax.random.normal(jax.random.key(0), (n, n))
    b = jax.random.normal(jax.random.key(1), (n, n)) / n
    f = jax.jit(lambda a, b: a @ b)
    return lambda: f(a, b).block_until_ready(), 2 * n**3


def make_chain(batch, hidden, length=256):
    """length dependent [batch,hidden]x[hidden,hidden] matmuls (ReLU between) in one lax.scan."""
    x = jax.random.normal(jax.random.key(0), (batch, hidden))
    w = jax.random.normal(jax.random.key(1), (hidden, hidden)) / hidden**0.5
    f = jax.jit(lambda x, w: jax.lax.scan(lambda c, _: (jax.nn.relu(c @ w), None), x, None, length=length)[0])
    return lambda: f(x, w).block_until_ready(), 2 * batch * hidden * hidden * length


def roofline_rate(rate_here: float, rounds: int, threads: int) -> tuple[float, float | None]:
    """The roofline in FLOP/s: the better 2048^3 rate of either XLA dot library (this process runs
    guitar_jax's Eigen dots; YNNPACK's comes from a fresh process). Also returns YNNPACK's GFLOP/s."""
    ynn = ynnpack_matmul_gflops(repeats=3 * rounds, threads=threads)
    return max(rate_here, (ynn or 0.0) * 1e9), ynn


def timed(fn, reps):
    fn()
    t = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t) / reps


def measure(args, rounds: int, threads: int, extra: dict | None = None) -> tuple[dict, dict]:
    """Builds and times every variant, plus any `extra` {name: (fn, state)} (run.py's PPO update),
    interleaved round by round. Returns the result dict and the best seconds of each extra."""
    data = fake_data(jax.random.key(42), BUFFER, args.obs, args.act)
    t0 = time.perf_counter()
    ours_fn, ours_state, ours_xla = make_ours(args, data)
    adam_fn, adam_state, _ = make_ours(args, data, optimistic=False)
    sb3_fn, sb3_state, _ = make_ours(args, data, actor_uses_updated_critic=True)
    brax_fn, brax_state, brax_xla = make_brax(args, data)
    runs = {"ours": [ours_fn, ours_state], "adam": [adam_fn, adam_state], "sb3_order": [sb3_fn, sb3_state],
            "brax": [brax_fn, brax_state], **{k: list(v) for k, v in (extra or {}).items()}}
    mm_big, mm_big_flops = make_matmul(2048)
    mm_chain, mm_chain_flops = make_chain(args.batch, args.hidden)
    compile_s = time.perf_counter() - t0

    # Warm-up: first executions allocate, and Brax's step compiles again on its 2nd and 3rd calls
    # (its replay state comes back with other types), so 3 calls before any timing.
    for _ in range(3):
        for run in runs.values():
            run[1] = run[0](run[1])
    jax.block_until_ready([run[1] for run in runs.values()])
    best = {name: 1e9 for name in ["mm", "chain", *runs]}
    for _ in range(rounds):
        best["mm"] = min(best["mm"], timed(mm_big, 3))
        best["chain"] = min(best["chain"], timed(mm_chain, 3))
        for name, run in runs.items():
            t, run[1] = time_once(run[0], run[1])
            best[name] = min(best[name], t)

    g = args.grad_steps
    ours_ups, brax_ups = g / best["ours"], g / best["brax"]
    mm_rate_here = mm_big_flops / best["mm"]
    mm_rate, ynn = roofline_rate(mm_rate_here, rounds, threads)
    chain_rate = mm_chain_flops / best["chain"]
    ours_flops = analytic_flops(args.obs, args.act, args.hidden, args.batch, policy_forwards=2, split_critic_input=True)
    brax_flops = analytic_flops(args.obs, args.act, args.hidden, args.batch, policy_forwards=3)
    result = {
        "benchmark": "sac_update",
        "machine": f"{platform.processor() or platform.machine()}, {threads} cores (affinity), jax {jax.__version__}",
        "batch": args.batch, "obs": args.obs, "act": args.act, "hidden": [args.hidden] * 2,
        "grad_steps_per_call": g, "gsde": args.gsde,
        "matmul_gflops_2048": mm_rate / 1e9,
        "matmul_gflops_2048_this_process": mm_rate_here / 1e9,
        "matmul_gflops_2048_ynnpack": ynn,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "matmul_gflops_256_chain": chain_rate / 1e9,
        "ours_updates_per_s": ours_ups,
        "brax_updates_per_s": brax_ups,
        "ours_over_brax": ours_ups / brax_ups,
        # Ours with Brax's optimiser (Adam, constant lr) instead of the paper's optimistic Adam.
        "ours_adam_updates_per_s": g / best["adam"],
        "ours_adam_over_brax": g / best["adam"] / brax_ups,
        # Ours with the actor stepped against the updated critics (SB3's order, the paper's code).
        "ours_sb3_order_updates_per_s": g / best["sb3_order"],
        "ours_gflop_per_update": ours_flops / 1e9,
        "brax_gflop_per_update": brax_flops / 1e9,
        "ours_xla_gflop_per_update": ours_xla / 1e9,
        "brax_xla_gflop_per_update": brax_xla / 1e9,
        # Achieved matmul rate over the machine's 2048^3 rate: the roofline fraction.
        "ours_roofline_fraction": ours_ups * ours_flops / mm_rate,
        "brax_roofline_fraction": brax_ups * brax_flops / mm_rate,
        # Same, counting Brax's FLOPs (0.65 GFLOP) for both: the useful work of one SAC update.
        "ours_roofline_fraction_brax_flops": ours_ups * brax_flops / mm_rate,
        "ours_chain_fraction": ours_ups * ours_flops / chain_rate,
        "compile_s": compile_s,
        "rounds": rounds,
        "load_avg_1m": os.getloadavg()[0],
    }
    return result, {name: best[name] for name in (extra or {})}


def main(argv=None):
    args = parse(argv)
    pin_cpus(args.threads)  # before the first computation: XLA sizes its thread pool to the affinity
    r, _ = measure(args, args.rounds, args.threads)
    print(json.dumps(r))
    print(
        f"| {r['machine']} | matmul {r['matmul_gflops_2048']:.0f} GFLOP/s (256-chain {r['matmul_gflops_256_chain']:.0f}) "
        f"| ours {r['ours_updates_per_s']:.1f} upd/s = {r['ours_roofline_fraction']:.2f} roofline "
        f"| brax {r['brax_updates_per_s']:.1f} upd/s = {r['brax_roofline_fraction']:.2f} roofline "
        f"| ours/brax {r['ours_over_brax']:.2f} (with Adam as Brax: {r['ours_adam_over_brax']:.2f}) |"
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(r, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
