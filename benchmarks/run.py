"""The benchmark suite: every row side by side in one process, one JSON and one markdown table.

    python -m benchmarks                 # full CPU suite (about 40 min on 2 cores, warm compile cache)
    python -m benchmarks --quick         # fewer envs, sizes and steps (about 10 min, warm cache)
    python -m benchmarks --only 1 3      # some rows (numbers or names: env update loop sb3 brax sweep)
    python -m benchmarks --gpu           # the same rows at large batch (4096+ envs) on a GPU
    python -m benchmarks --gpu --smoke   # tiny sizes on any machine: checks the GPU code path
    python -m benchmarks --gpu --only 5 --peer-algos ppo   # one half of row 5 (on a GPU each half
                                         # fills most of a 10-minute device call)

Rows:
  1 env     env steps/s of TrainEnv (auto-reset from a ResetBuffer) vs raw jit(vmap(mjx.step)) in
            lax.scan (env_throughput.py), and vs native MuJoCo rollout on the same model (native_rollout.py).
  2 update  SAC and PPO updates/s vs the measured float32 matmul roofline; Brax's SAC update (sac_update.py,
            ppo_update.py), timed in alternation.
  3 loop    the full GUITAR loop (irl.make, SAC at UTD 1) in env steps/s as the env batch grows (guitar_loop.py),
            and the GUITAR loop with PPO (Brax's Ant layout) at large batch (guitar_ppo.py).
  4 sb3     stable-baselines3 SAC (paper hyperparameters) on gymnasium's Ant-v5 / Humanoid-v5 vs our
            GUITAR loop at the same UTD (sb3_ref.py; needs pip install -e .[bench]).
  5 brax    Brax's sac.train / ppo.train vs our plain SAC / PPO on our Ant env, same env count and UTD,
            and the GUITAR loop vs Brax SAC (brax_peer.py, vs_brax.py), once with the paper preset's SAC
            and once with Brax's SAC settings (Adam, constant lr, no gSDE: guitar_loop.py --brax-solver).
  6 sweep   a sweep of GUITAR and MM learners in one program (gj.irl.make_sweep) on humanoid_long_thigh with
            the paper preset's SAC: aggregate and per-learner env steps/s against the number of learners
            (1, 2, 4 on a CPU, small; 1, 5, 15, 30 with --gpu) and against the visible devices (sweep.py).

Writes benchmarks/results/<machine>-<date>[-quick|-gpu|-smoke][-only-...].json and prints the
table (row, ours, reference, ratio, goal, command). A row that fails is reported as failed and
the others still run. The compile cache (JAX_COMPILATION_CACHE_DIR) makes reruns much faster:
on 2 cores a cold compile of one GUITAR loop config takes minutes.
"""

import argparse
import dataclasses
import datetime
import json
import os
import sys
import time
import traceback

import numpy as np

ROW_NAMES = {"1": "env", "2": "update", "3": "loop", "4": "sb3", "5": "brax", "6": "sweep"}


@dataclasses.dataclass(frozen=True)
class Profile:
    name: str
    env_names: tuple = ("ant", "humanoid")  # rows 1 and 4
    env_batch: int = 256
    env_steps: int = 100  # env steps per timed rollout (row 1)
    native_threads: int = 2
    sac_grad_steps: int = 64  # gradient steps per timed SAC update call (row 2)
    update_rounds: int = 5
    ppo_envs: int = 256  # row 2: PPOConfig defaults (Brax's Ant layout) on this many envs
    ppo: dict = dataclasses.field(default_factory=dict)  # PPOConfig overrides of row 2
    loop_sizes: tuple = (1, 16, 64, 256, 1024)
    loop_repeats: int = 2
    ppo_loop_sizes: tuple = (256,)  # N of the GUITAR loop with PPO (PPOConfig's layout: unroll 5 x 16 unrolls)
    # its learner samples' sources (Config.learner_source); the GPU profile adds "rollout", the
    # source that reaches 1M env steps/s (the sequential learner episodes cost ~1.6 s per update there)
    ppo_learner_sources: tuple = ("episodes",)
    compare_envs: int = 16  # N of the GUITAR loop in rows 4 and 5 (paper.toml: 16)
    sb3_timed_steps: int = 1024
    sb3_learning_starts: int | None = None  # None: paper.toml's 10,000
    peer: dict = dataclasses.field(default_factory=dict)  # brax_peer.PeerSizes overrides
    peer_algos: tuple = ("sac", "ppo")
    sweep_learners: tuple = (1, 2, 4)  # row 6: learners per program
    sweep_small: bool = True  # row 6: the CPU departures of benchmarks/sweep.py (CPU_SMALL)


# --quick runs a subset of the full suite's rows at the same shapes (so one compile cache serves
# both; a cold compile of a GUITAR loop config takes minutes on 2 cores) with fewer timing rounds.
PROFILES = {
    "full": Profile("full"),
    "quick": Profile("quick", env_names=("ant",), update_rounds=2, loop_sizes=(1, 16, 64), sb3_timed_steps=256),
    "gpu": Profile("gpu", env_batch=4096, native_threads=os.cpu_count() or 2, ppo_envs=4096,
                   loop_sizes=(256, 1024, 4096, 16384), compare_envs=4096, ppo_loop_sizes=(4096, 8192),
                   ppo_learner_sources=("episodes", "rollout"), sb3_timed_steps=1024,
                   sweep_learners=(1, 5, 15, 30), sweep_small=False,
                   peer={"sac_envs": 4096, "sac_chunk_calls": 8, "sac_learning_starts": 8192, "sac_buffer": 1_000_000,
                         "ppo_envs": 4096, "ppo_unroll": 5, "ppo_unrolls": 16, "ppo_minibatches": 32,
                         "ppo_chunk_calls": 5, "eval_episodes": 16}),
}


def smoke(p: Profile) -> Profile:
    """Profile `p`'s code path at the quick profile's shapes (so a warm compile cache from a
    --quick run serves it) with one timing round each: checks e.g. the GPU path on a CPU in
    minutes. Its numbers mean little."""
    q = PROFILES["quick"]
    return dataclasses.replace(
        q, name=p.name + "-smoke", native_threads=p.native_threads, update_rounds=1, loop_sizes=(q.compare_envs,),
        ppo_learner_sources=p.ppo_learner_sources,
        loop_repeats=1, sb3_timed_steps=64, sb3_learning_starts=256, sweep_learners=(1, 2))


def _fmt(x, unit=""):
    if x is None:
        return "—"
    if isinstance(x, str):
        return x
    if abs(x) >= 100:
        s = f"{x:,.0f}"
    elif abs(x) >= 10:
        s = f"{x:.1f}"
    else:
        s = f"{x:.3g}"
    return s + unit


def table_row(row, ours, reference, ratio, goal, command, met=None):
    return {"row": row, "ours": ours, "reference": reference, "ratio": ratio, "goal": goal, "command": command,
            "met": met}


# --- row 1 ------------------------------------------------------------------------------------
def row_env(p: Profile, ctx: dict) -> tuple[dict, list]:
    from benchmarks import env_throughput, native_rollout

    out, table = {}, []
    for name in p.env_names:
        print(f"[1] env throughput {name} B={p.env_batch}", flush=True)
        mjx_res = env_throughput.measure(name, p.env_batch, p.env_steps)[0]  # one row: the default auto-reset
        native = native_rollout.measure(name, p.env_batch, p.env_steps * mjx_res["substeps"], threads=p.native_threads)
        out[name] = {"mjx": mjx_res, "native": native}
        w, r, n = mjx_res["wrapped_env_steps_per_s"], mjx_res["raw_env_steps_per_s"], native["native_env_steps_per_s"]
        cmd = f"python benchmarks/env_throughput.py --envs {name} --batch {p.env_batch} --steps {p.env_steps}"
        table.append(table_row(f"1 env layer vs raw MJX ({name}, B={p.env_batch})", f"{_fmt(w)} env steps/s",
                               f"{_fmt(r)} (raw mjx.step, per substep)", mjx_res["ratio"], ">= 0.8x", cmd,
                               mjx_res["ratio"] >= 0.8))
        cmd = (f"python benchmarks/native_rollout.py --envs {name} --batch {p.env_batch} "
               f"--substeps {p.env_steps * mjx_res['substeps']} --threads {p.native_threads}")
        table.append(table_row(f"1 env layer vs native MuJoCo ({name}, B={p.env_batch}, {p.native_threads} threads)",
                               f"{_fmt(w)} env steps/s", f"{_fmt(n)} (mujoco.rollout)", w / n,
                               "— (physical limit)", cmd))
    return out, table


# --- row 2 ------------------------------------------------------------------------------------
def row_update(p: Profile, ctx: dict) -> tuple[dict, list]:
    from benchmarks import ppo_update
    from benchmarks import sac_update as su
    from guitar_jax.agents import ppo

    args = argparse.Namespace(batch=256, grad_steps=p.sac_grad_steps, hidden=256, obs=27, act=8, gsde=False)
    print(f"[2] updates: SAC ({args.grad_steps} grad steps/call, batch {args.batch}), Brax SAC, PPO on "
          f"{p.ppo_envs} envs, matmul", flush=True)
    ppo_cfg = ppo.PPOConfig(**p.ppo)
    ppo_fn, ppo_state, ppo_info = ppo_update.make(ppo_cfg, p.ppo_envs)
    # sac_update.measure times the SAC variants and the matmul roofline; the PPO update joins its rounds.
    res, extra = su.measure(args, p.update_rounds, os.cpu_count() or 1, extra={"ppo": (ppo_fn, ppo_state)})
    g = args.grad_steps
    mm_rate = res["matmul_gflops_2048"] * 1e9
    ours_flops = res["ours_gflop_per_update"] * 1e9
    ours_ups, brax_ups, adam_ups = res["ours_updates_per_s"], res["brax_updates_per_s"], res["ours_adam_updates_per_s"]
    ppo_mb_ups = ppo_info["updates_per_step"] / extra["ppo"]
    ppo_rate = ppo_info["flop_per_step"] / extra["ppo"]
    # Keys as before the refactor: the SAC figures carry a "sac_" prefix.
    sac_keys = ("ours", "brax")
    out = {
        **{("sac_" + k if k.startswith(sac_keys) else k): v for k, v in res.items() if k not in ("benchmark", "machine")},
        "ppo_config": dataclasses.asdict(ppo_cfg), "ppo_envs": p.ppo_envs, **{f"ppo_{k}": v for k, v in ppo_info.items()},
        "ppo_step_s": extra["ppo"], "ppo_minibatch_updates_per_s": ppo_mb_ups,
        "ppo_gflop_per_s": ppo_rate / 1e9, "ppo_roofline_fraction": ppo_rate / mm_rate,
    }
    cmd_sac = f"python benchmarks/sac_update.py --grad-steps {g} --rounds {p.update_rounds}"
    roof = f"{_fmt(mm_rate / 1e9)} GFLOP/s matmul (2048^3)"
    table = [
        table_row("2 SAC update vs f32 matmul roofline (batch 256, 2x256)",
                  f"{_fmt(ours_ups)} upd/s = {_fmt(ours_ups * ours_flops / 1e9)} GFLOP/s",
                  f"{_fmt(mm_rate / ours_flops)} upd/s at {roof}", ours_ups * ours_flops / mm_rate, "— (fraction)",
                  cmd_sac),
        table_row("2 SAC update: ours (paper: optimistic Adam, linear lr) vs Brax's SAC update", f"{_fmt(ours_ups)} upd/s",
                  f"{_fmt(brax_ups)} upd/s (Brax)", ours_ups / brax_ups, ">= 1x", cmd_sac, ours_ups / brax_ups >= 1),
        table_row("2 SAC update: ours with Brax's optimiser (Adam, constant lr) vs Brax's", f"{_fmt(adam_ups)} upd/s",
                  f"{_fmt(brax_ups)} upd/s (Brax)", adam_ups / brax_ups, ">= 1x", cmd_sac, adam_ups / brax_ups >= 1),
        table_row(f"2 PPO minibatch update vs roofline ({p.ppo_envs} envs, minibatch {ppo_info['minibatch']})",
                  f"{_fmt(ppo_mb_ups)} upd/s = {_fmt(ppo_rate / 1e9)} GFLOP/s",
                  f"{_fmt(mm_rate / ppo_info['flop_per_step'] * ppo_info['updates_per_step'])} upd/s at {roof}",
                  ppo_rate / mm_rate, "— (fraction)", f"python benchmarks/ppo_update.py --envs {p.ppo_envs}"),
    ]
    return out, table


# --- row 3 ------------------------------------------------------------------------------------
def loop_results(p: Profile, ctx: dict, env_name: str, sizes) -> dict:
    """GUITAR loop rows per N, measured once per process (rows 4 and 5 reuse row 3's). The
    anchor N (profile.compare_envs), where two budgets separate solver and overhead, is measured
    along with the first request of each env."""
    from benchmarks import guitar_loop

    cache = ctx.setdefault("loop", {})
    missing = [n for n in sizes if (env_name, n) not in cache]
    if missing:
        if (env_name, p.compare_envs) not in cache and p.compare_envs not in missing:
            missing = [p.compare_envs] + missing
        keep = ctx.setdefault("builds", {}).setdefault(env_name, {})
        res = guitar_loop.measure(env_name, missing, anchor=p.compare_envs if p.compare_envs in missing else None,
                                  repeats=p.loop_repeats, keep=keep,
                                  overhead=None if p.compare_envs in missing else
                                  cache[(env_name, p.compare_envs)]["overhead_s_per_iteration"])
        for r in res["rows"]:
            cache[(env_name, r["num_envs"])] = r
    return {n: cache[(env_name, n)] for n in sizes}


def loop_now(p: Profile, ctx: dict, env_name: str) -> dict:
    """The GUITAR loop at compare_envs, timed again right now (after a reference row), with the
    compiled budgets kept from its first measurement; that first measurement if none are kept."""
    from benchmarks import guitar_loop

    first = loop_results(p, ctx, env_name, [p.compare_envs])[p.compare_envs]
    builds = ctx.get("builds", {}).get(env_name, {}).get("builds")
    if not builds:
        return {"first": first, "now": None, "env_steps_per_s": first["paper"]["env_steps_per_s"]}
    now = guitar_loop.retime(builds, p.compare_envs, repeats=max(5, p.loop_repeats))
    return {"first": first, "now": now, "env_steps_per_s": now["paper"]["env_steps_per_s"]}


def row_loop(p: Profile, ctx: dict) -> tuple[dict, list]:
    print(f"[3] GUITAR loop ant, N in {list(p.loop_sizes)}", flush=True)
    res = loop_results(p, ctx, "ant", p.loop_sizes)
    table = []
    for n, r in res.items():
        pp = r["paper"]
        table.append(table_row(
            f"3 GUITAR loop, ant, N={n} (train_freq {r['train_freq']}, {r['grad_steps_per_call']} grad steps/call, UTD 1)",
            f"{_fmt(pp['env_steps_per_s'])} env steps/s = {_fmt(pp['s_per_env_step'] * 1e3)} ms/env step = "
            f"{_fmt(pp['s_per_grad_step'] * 1e3)} ms/grad step",
            f"solver {_fmt(r['solver_s_per_grad_step'] * 1e3)} ms/grad step; disc+rollout "
            f"{_fmt(r['overhead_s_per_iteration'])} s per {pp['disc_every']} steps", None, "—",
            f"python benchmarks/guitar_loop.py --envs {n}"))
    from benchmarks import guitar_ppo

    gpu = p.name == "gpu"
    layout = guitar_ppo.DEFAULT_LAYOUT
    ppo_rows = {}
    for source in p.ppo_learner_sources:
        for n in p.ppo_loop_sizes:
            print(f"[3] GUITAR loop with PPO, ant, N={n}, learner samples from {source}", flush=True)
            try:
                r = guitar_ppo.measure("ant", n, layout, repeats=max(3, p.loop_repeats), learner_source=source)
            except ValueError as err:  # the rollout source needs num_envs / 32 start-only envs (irl/loop.py)
                if source == "episodes":
                    raise
                table.append(table_row(f"3 GUITAR loop with PPO, ant, N={n}, learner samples: {source}",
                                       f"not run at this size: {err}", "—", None, "—",
                                       f"python benchmarks/guitar_ppo.py --envs {n} --learner-source {source}"))
                continue
            # keys: N alone for the default source (the JSON layout before 2026-12-21), N-source otherwise
            ppo_rows[str(n) if source == "episodes" else f"{n}-{source}"] = r
            sps = r["measured_env_steps_per_s"]
            flag = "" if source == "episodes" else f" --learner-source {source}"
            table.append(table_row(
                f"3 GUITAR loop with PPO, ant, N={n}, learner samples: {source} ({guitar_ppo.describe(layout)}; "
                f"disc every {r['measured_disc_every']:,} env steps)",
                f"{_fmt(sps)} env steps/s", f"PPO calls alone {_fmt(r['solver_env_steps_per_s'])} env steps/s; "
                f"learner samples + disc {_fmt(r['overhead_s_per_iteration'])} s per iteration",
                None, ">= 1,000,000 env steps/s on one H100" if gpu else "—",
                f"python benchmarks/guitar_ppo.py --envs {n}{flag}", (sps >= 1e6) if gpu else None))
    return {**{str(n): r for n, r in res.items()}, "ppo": ppo_rows}, table


# --- row 4 ------------------------------------------------------------------------------------
def row_sb3(p: Profile, ctx: dict) -> tuple[dict, list]:
    from benchmarks import sb3_ref

    if not sb3_ref.available():
        print(f"[4] SB3: {sb3_ref.SKIP}", flush=True)
        return {"skipped": sb3_ref.SKIP}, [table_row("4 GUITAR loop vs SB3 SAC", sb3_ref.SKIP, "—", None, ">= 2x",
                                                     'pip install -e ".[bench]"')]
    out, table = {}, []
    n = p.compare_envs
    for name in p.env_names:
        gym_id = sb3_ref.GYM_IDS[name]
        print(f"[4] SB3 SAC on {gym_id}", flush=True)
        ref = sb3_ref.measure_subprocess(gym_id, p.sb3_timed_steps, learning_starts=p.sb3_learning_starts)
        ours = loop_now(p, ctx, name)
        ours_sps = ours["env_steps_per_s"]
        ratio = ours_sps / ref["env_steps_per_s"]
        out[name] = {"sb3": ref, "guitar_loop": ours}
        if name != "ant":  # row 5 retimes ant only; a humanoid state holds a 2 GB replay buffer
            ctx.get("builds", {}).pop(name, None)
        table.append(table_row(
            f"4 GUITAR loop ({name}, N={n}) vs SB3 SAC ({gym_id}, {ref['num_envs']} envs), UTD 1",
            f"{_fmt(ours_sps)} env steps/s", f"{_fmt(ref['env_steps_per_s'])} env steps/s (SB3, torch "
            f"{ref['torch_threads']} thread{'s' if ref['torch_threads'] > 1 else ''})", ratio, ">= 2x",
            f"python benchmarks/sb3_ref.py --env {gym_id} --timed-steps {p.sb3_timed_steps}", ratio >= 2))
    return out, table


# --- row 5 ------------------------------------------------------------------------------------
def loop_budgets(p: Profile, ctx: dict) -> dict:
    """The GUITAR loop's two compiled budgets (1 and 3 solver calls) at compare_envs on ant: with
    the paper preset (kept from row 3, or measured now) and with SAC as Brax's sac.train runs it
    (Adam at a constant lr, no gSDE; guitar_loop.BRAX_SOLVER), the like-for-like line."""
    import guitar_jax as gj
    from benchmarks import guitar_loop

    loop_results(p, ctx, "ant", [p.compare_envs])
    paper = ctx["builds"]["ant"]["builds"]
    env = gj.make_env("ant")
    expert, resets = guitar_loop.synthetic_expert(env), guitar_loop.reset_buffer(env)
    brax_solver = [guitar_loop.build(env, "ant", p.compare_envs, k, expert, resets, guitar_loop.BRAX_SOLVER)
                   for k in (paper[0]["calls"], paper[1]["calls"])]
    return {"paper": paper, "brax_solver": brax_solver}


def interleaved_loop_rates(loops: dict, rounds: list, epoch_sps: list, num_envs: int, warmup: int = 2) -> dict:
    """Pairs the loop's round after Brax's epoch i with that epoch (i >= warmup: Brax's first epoch
    compiles and its steady figure drops it too): per loop, the median over pairs of the loop's
    env steps/s, of Brax's, and of their ratio. A burst of load on the shared machine then hits
    both sides of a pair, where two trainers timed one after the other (this row until
    2026-12-15) each met their own load: our ratio swung 0.72-1.15x between runs."""
    from benchmarks import guitar_loop

    pairs = [(starts, epoch_sps[i - 1]) for i, starts in rounds if i >= warmup and i - 1 < len(epoch_sps)]
    out = {}
    for name, (lo, hi) in loops.items():
        rates = guitar_loop.round_rates(lo, hi, num_envs, [start[name] for start, _ in pairs])
        ratios = [r / b for r, (_, b) in zip(rates, pairs)]
        out[name] = {"env_steps_per_s": float(np.median(rates)), "brax_env_steps_per_s": float(np.median([b for _, b in pairs])),
                     "ratio": float(np.median(ratios)), "rates": rates, "brax_epoch_sps": [b for _, b in pairs],
                     "ratios": ratios, "disc_every": guitar_loop.project(num_envs, 1.0, 0.0)["disc_every"]}
    return out


def row_brax(p: Profile, ctx: dict) -> tuple[dict, list]:
    from benchmarks import brax_peer, guitar_loop

    sizes = brax_peer.PeerSizes(**p.peer)
    print(f"[5] Brax peer: {sizes}", flush=True)
    res = {}
    table = []
    cmd = "python -m benchmarks --only 5"
    if "sac" in p.peer_algos:
        loops = loop_budgets(p, ctx)
        builds = loops["paper"] + loops["brax_solver"]
        rounds = []  # (Brax progress report i, {loop: index in its times_s of the round run right after it})

        def between(i):
            rounds.append((i, {name: len(lo["times_s"]) for name, (lo, _) in loops.items()}))
            for b in builds:
                guitar_loop.run_once(b)

        res.update(brax_peer.measure("ant", sizes, ("sac",), between_brax_sac=between))
        r = res["sac"]
        inter = interleaved_loop_rates(loops, rounds, r["brax"]["epoch_sps"], p.compare_envs)
        res["guitar_loop_interleaved"] = inter
        for b in loops["brax_solver"]:  # frees their replay buffers
            b.pop("state", None)
            b.pop("step", None)
        o, b = r["ours"]["steady_env_steps_per_s"], r["brax"]["steady_env_steps_per_s"]
        table.append(table_row(f"5 plain SAC: ours vs Brax sac.train (ant, N={r['num_envs']}, UTD {r['utd']:g}; "
                               "one after the other)", f"{_fmt(o)} env steps/s", f"{_fmt(b)} env steps/s (Brax)",
                               o / b, "—", "python benchmarks/brax_peer.py --algos sac"))
        for name, label in (("paper", "paper preset"), ("brax_solver", "Brax's SAC settings")):
            x = inter[name]
            table.append(table_row(
                f"5 GUITAR loop, {label} (ant, N={p.compare_envs}) vs Brax SAC plain RL (N={r['num_envs']}), UTD 1, "
                f"in alternation (median of {len(x['ratios'])} pairs)", f"{_fmt(x['env_steps_per_s'])} env steps/s",
                f"{_fmt(x['brax_env_steps_per_s'])} env steps/s (Brax)", x["ratio"], ">= 1x", cmd, x["ratio"] >= 1))
        ctx.get("save_partial", lambda raw, rows: None)(res, table)  # a run cut in the PPO half keeps these
    if "ppo" in p.peer_algos:
        res.update({k: v for k, v in brax_peer.measure("ant", sizes, ("ppo",)).items() if k == "ppo"})
    if "ppo" in res:
        r = res["ppo"]
        o, b = r["ours"]["steady_env_steps_per_s"], r["brax"]["steady_env_steps_per_s"]
        table.append(table_row(f"5 plain PPO: ours vs Brax ppo.train (ant, N={r['num_envs']}, batch {r['batch']}, "
                               f"{r['updates_per_batch']} updates/batch)", f"{_fmt(o)} env steps/s",
                               f"{_fmt(b)} env steps/s (Brax)", o / b, "—", "python benchmarks/brax_peer.py --algos ppo"))
    return res, table


# --- row 6 ------------------------------------------------------------------------------------
def row_sweep(p: Profile, ctx: dict) -> tuple[dict, list]:
    from benchmarks import sweep

    print(f"[6] sweep of learners on {sweep.ENV}, M in {list(p.sweep_learners)}", flush=True)
    res = sweep.measure(sweep.ENV, p.sweep_learners, small=p.sweep_small, repeats=max(2, p.loop_repeats))
    size = "small: disc_every 640, 1 learner episode" if p.sweep_small else "paper sizes"
    flags = " ".join(str(m) for m in p.sweep_learners) + ("" if p.sweep_small else " --no-small")
    cmd = f"python benchmarks/sweep.py --learners {flags}"
    one = res["by_learners"][0]
    table = []
    for r in res["by_learners"]:
        outside = (f"; outside training {r['overhead_per_period_s']:.1f} s per evaluation period "
                   f"({100 * r['overhead_fraction']:.0f}%: evaluation {r['eval_s']:.1f} s, checkpoint "
                   f"{r['checkpoint_incremental_s']:.1f} s)") if "overhead_per_period_s" in r else ""
        table.append(table_row(
            f"6 sweep, {sweep.ENV}, paper SAC ({size}), {r['learners']} learner(s) in one program",
            f"{_fmt(r['aggregate_env_steps_per_s'])} env steps/s in all = {_fmt(r['per_learner_env_steps_per_s'])} "
            f"per learner{outside}", f"{_fmt(one['per_learner_env_steps_per_s'])} per learner alone",
            r["per_learner_env_steps_per_s"] / one["per_learner_env_steps_per_s"], "— (per-learner fraction)", cmd))
    base = res["by_devices"][0]
    for r in res["by_devices"]:
        table.append(table_row(
            f"6 sweep of {r['learners']} learners over {r['devices']} device(s)",
            f"{_fmt(r['aggregate_env_steps_per_s'])} env steps/s in all",
            f"{_fmt(base['aggregate_env_steps_per_s'])} on {base['devices']} device(s)",
            r["aggregate_env_steps_per_s"] / base["aggregate_env_steps_per_s"], "—", cmd))
    return res, table


ROWS = {"1": row_env, "2": row_update, "3": row_loop, "4": row_sb3, "5": row_brax, "6": row_sweep}


def markdown(table: list) -> str:
    lines = ["| row | ours | reference | ratio | goal | command |", "|---|---|---|---|---|---|"]
    for t in table:
        ratio = "—" if t["ratio"] is None else f"{t['ratio']:.2f}x"
        if t["met"] is not None:
            ratio += " (met)" if t["met"] else " (missed)"
        lines.append(f"| {t['row']} | {t['ours']} | {t['reference']} | {ratio} | {t['goal']} | `{t['command']}` |")
    return "\n".join(lines)


def parse(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--quick", action="store_true", help="fewer envs, sizes and steps (about 10 min on 2 cores)")
    p.add_argument("--only", nargs="+", metavar="ROW", help="rows to run: 1-6 or env update loop sb3 brax sweep")
    p.add_argument("--gpu", action="store_true", help="large-batch sizes (4096+ envs) for a GPU machine")
    p.add_argument("--smoke", action="store_true", help="tiny sizes: checks the selected profile's code path")
    p.add_argument("--no-write", action="store_true", help="print the table only")
    p.add_argument("--peer-algos", nargs="+", choices=("sac", "ppo"), default=None,
                   help="row 5's Brax comparisons to run (default both; on a GPU one 10-minute call holds one)")
    args = p.parse_args(argv)
    if args.quick and args.gpu:
        p.error("--quick and --gpu are different profiles; pick one")
    names = {v: k for k, v in ROW_NAMES.items()}
    rows = []
    for r in args.only or list(ROWS):
        key = names.get(r, r)
        if key not in ROWS:
            p.error(f"unknown row {r!r}; valid: {', '.join(f'{k} ({v})' for k, v in ROW_NAMES.items())}")
        if key not in rows:
            rows.append(key)
    args.rows = sorted(rows)
    return args


def main(argv=None):
    args = parse(argv)
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(os.path.dirname(os.path.dirname(
        os.path.abspath(__file__))), ".jax_cache"))
    import jax

    from benchmarks.common import machine, write_result

    profile = PROFILES["gpu" if args.gpu else "quick" if args.quick else "full"]
    if args.smoke:
        profile = smoke(profile)
    if args.peer_algos:
        profile = dataclasses.replace(profile, peer_algos=tuple(args.peer_algos))
    platform = jax.devices()[0].platform
    if args.gpu and platform != "gpu":
        print(f"warning: --gpu on a {platform} machine ({jax.devices()[0].device_kind})", flush=True)
    command = "python -m benchmarks" + "".join(f" {a}" for a in (argv if argv is not None else sys.argv[1:]))
    print(f"{command}: profile {profile.name}, rows {args.rows}, machine {machine()}, "
          f"devices {[d.device_kind for d in jax.devices()]}", flush=True)
    ctx, results, table, errors = {}, {}, [], {}
    t_start, load_start = time.perf_counter(), os.getloadavg()[0]
    suffix = "" if profile.name == "full" else f"-{profile.name}"
    if args.only:
        suffix += "-only-" + "-".join(args.rows)
    if args.peer_algos:  # row 5's halves run apart write apart
        suffix += "-peer-" + "-".join(profile.peer_algos)

    def write(done: bool, partial: tuple = ()):
        """The JSON so far (rewritten after every row, so a run cut short keeps its finished rows);
        partial: (key, raw, rows) of a row still running, saved as far as it got."""
        rows_so_far, results_so_far = table, results
        if partial:
            key, raw, rows = partial
            rows_so_far = table + rows
            results_so_far = {**results, f"{key}-{ROW_NAMES[key]}": {"partial": True, **raw}}
        payload = {"command": command, "profile": dataclasses.asdict(profile), "rows_run": args.rows,
                   "complete": done, "wall_s": time.perf_counter() - t_start, "load_avg_1m_start": load_start,
                   "load_avg_1m_end": os.getloadavg()[0], "cpu_count": os.cpu_count(),
                   "python": sys.version.split()[0], "table": rows_so_far, "markdown": markdown(rows_so_far),
                   "errors": errors, "results": _jsonable(results_so_far)}
        path = write_result("suite", payload)
        final = path.with_name(f"{machine()}-{datetime.date.today().isoformat()}{suffix}.json")
        path.replace(final)
        return final

    for key in args.rows:
        t0 = time.perf_counter()
        if not args.no_write:
            ctx["save_partial"] = lambda raw, rows, key=key: write(done=False, partial=(key, raw, rows))
        try:
            raw, rows = ROWS[key](profile, ctx)
        except Exception as err:  # one failing row must not lose the others
            traceback.print_exc()
            errors[key] = f"{type(err).__name__}: {err}"
            raw, rows = {"error": errors[key]}, [table_row(f"{key} {ROW_NAMES[key]}", f"failed: {errors[key][:200]}",
                                                           "—", None, "—", f"python -m benchmarks --only {key}")]
        raw = {"wall_s": time.perf_counter() - t0, **raw} if isinstance(raw, dict) else raw
        results[f"{key}-{ROW_NAMES[key]}"] = raw
        table += rows
        print(markdown(rows), flush=True)
        if not args.no_write:
            write(done=False)
    print("\n" + markdown(table))
    if not args.no_write:
        print(f"wrote {write(done=True)}")
    return 1 if errors else 0


def _jsonable(x):
    return json.loads(json.dumps(x, default=lambda o: o.item() if hasattr(o, "item") else str(o)))


if __name__ == "__main__":
    sys.exit(main())
