"""The main job: `python -m guitar_jax.run --env humanoid_long_thigh [--algo guitar] [--preset cpu]`.

Writes a run folder (config.json, metrics.jsonl, checkpoints/, references.json, curves.png,
summary.json) under --out, showing a progress bar with env steps, ground-truth return,
discriminator loss, steps per second and ETA.
"""

import argparse
import dataclasses
import datetime
import errno
import functools
import json
import logging
import math
import os
import shutil
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from guitar_jax import checkpoint, irl
from guitar_jax._xla_flags import prefer_eigen_dots
from guitar_jax.config import (ALGOS, Config, ConfigError, apply_overrides, config_from_dict, diff, load_config,
                               key_help, parse_sets)
from guitar_jax.evaluate import iqm, make_evaluator, standard_error
from guitar_jax.experiment import bc_policies, reference_returns, setup
from guitar_jax.irl.loop import auto_reset_mode
from guitar_jax.paths import cache_dir
from guitar_jax.plots import learning_curve
from guitar_jax.policy import save_learners
from guitar_jax.run_log import LOGGERS, RunLog

log = logging.getLogger("guitar_jax.run")  # not __name__: that is "__main__" under python -m


def _enable_compile_cache() -> None:
    """Persistent XLA cache: a second run of the same config skips its 15-60 s compiles.

    In the folder JAX already has (its $JAX_COMPILATION_CACHE_DIR, or jax_compilation_cache_dir
    set by the caller), else in the package's cache folder. The folder's path, as a string, is
    part of every cache key on this jaxlib (JAX puts the GPU autotune folder under it into the
    compile options), so the same folder named through a symlink misses every entry."""
    folder = jax.config.jax_compilation_cache_dir or str(cache_dir() / "xla")
    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 2.0)


def new_run_dir(out: Path, cfg: Config) -> Path:
    """out/<date>-<env>-<algo>-s<seed>, with -2, -3... appended: an existing folder is never reused."""
    return fresh_folder(out, f"{datetime.date.today().isoformat()}-{cfg.env}-{cfg.algo}-s{cfg.seed}")


def fresh_folder(out: Path, stem: str) -> Path:
    """A new folder out/<stem>, or out/<stem>-2, -3... where that exists."""
    path, n = Path(out) / stem, 1
    while path.exists():
        n += 1
        path = Path(out) / f"{stem}-{n}"
    return create_folder(path)


def create_folder(path: Path) -> Path:
    """mkdir -p of a run folder that must be new; ConfigError naming the folder and the fix."""
    try:
        path.mkdir(parents=True)
    except OSError as err:  # read-only or full disk, --out below a file, no permission, already there
        raise ConfigError(f"--out {path.parent}: cannot create the run folder {path} ({err.strerror or err}); "
                          f"choose a writable folder with --out") from err
    return path


def _host(x):
    x = np.asarray(x)
    return x.tolist() if x.ndim else x.item()


def _summarise(metrics: dict) -> dict:
    """Chunk metrics [iterations, seeds] -> scalars (nan-means; NaN where all are NaN, e.g. SAC's
    losses before learning_starts)."""
    nanmean = lambda v: float(np.nanmean(v)) if np.any(np.isfinite(v)) else float("nan")
    return {k: nanmean(np.asarray(v, np.float64)) for k, v in metrics.items()}


def run_bc(cfg: Config, exp, run_log: RunLog, key) -> dict:
    """BC(pi_E) / BC(pi_E + pi_B): train on the data and evaluate; no interaction. Every seed in
    one vmapped training program and one vmapped evaluation; seed s uses fold_in(key, s) for both."""
    datasets = [exp.expert] + ([exp.offline] if cfg.algo == "bc_mix" else [])
    keys = jnp.stack([jax.random.fold_in(key, s) for s in range(cfg.seeds)])
    network, params = bc_policies(cfg, datasets, keys)
    evaluator = jax.jit(jax.vmap(make_evaluator(exp.env, network, cfg.eval_episodes)))
    returns = [float(r) for r in jax.device_get(evaluator(params, keys)["eval/return"])]
    row = {"train/env_steps": 0, "eval/return": float(np.mean(returns)), "eval/returns": returns}
    run_log.write(row)
    return row


class NonFiniteError(FloatingPointError):
    """A loss or parameter became NaN/inf; the run stops and keeps its last good checkpoint."""


def check_references(references: dict, cfg: Config) -> None:
    """Stops a run whose reference returns are NaN/inf: its targets and curves would be meaningless."""
    bad = [name for name, value in references.items() if value is not None and not np.isfinite(value)]
    if bad:
        raise NonFiniteError(
            f"reference returns are not finite for {', '.join(bad)} on {cfg.env} ({references}); the physics or a "
            f"policy diverged while evaluating them. Nothing was trained; rerun with another --set seed=... or "
            f"--set reference_episodes=..., and report it if it repeats")


# Metrics that are NaN by design when no episode ended within a chunk.
_MAY_BE_NAN = ("train/episode_return", "train/episode_length")


def check_finite(metrics: dict, params, first_iteration: int, ckpt_dir: Path, members: list | None = None) -> None:
    """Stops the run, naming the quantity and the outer iteration (and, given `members`, the names of
    the metrics' columns, the first learner it hit), instead of training on NaNs."""
    bad = None
    # SAC's update metrics are NaN placeholders until its first gradient step (learning_starts
    # can outlast the first outer iterations: the paper's 10,000 env steps = one disc_every).
    grad_steps = metrics.get("train/grad_steps")
    for k, v in metrics.items():
        v = np.asarray(v)
        if k in _MAY_BE_NAN or not np.issubdtype(v.dtype, np.floating):
            continue
        finite = np.isfinite(v)
        if grad_steps is not None and k.startswith("train/"):
            finite = finite | (np.asarray(grad_steps) == 0).reshape(finite.shape)
        if np.all(finite):
            continue
        # v: [iterations, seeds]; the first iteration where any seed went non-finite, and that seed.
        by_column = finite.reshape(v.shape[0], -1)
        it = int(np.argmax(~np.all(by_column, axis=1)))
        if bad is None or it < bad[1]:
            bad = (k, it, int(np.argmax(~by_column[it])))
    if bad is None:
        leaves = jax.tree_util.tree_leaves_with_path(params)
        for path, x in leaves:
            if not np.all(np.isfinite(np.asarray(x))):
                bad = ("parameter " + jax.tree_util.keystr(path), None, None)
                break
    if bad is None:
        return
    name, it, column = bad
    if column is not None and members is not None:
        name += f" of {members[column]}"
    where = f"at outer iteration {first_iteration + it + 1}" if it is not None else \
        f"in outer iterations {first_iteration + 1}-{first_iteration + len(next(iter(metrics.values())))}"
    last = checkpoint.latest(ckpt_dir) if ckpt_dir.exists() else None
    raise NonFiniteError(
        f"{name} became non-finite (NaN or inf) {where}; the run stopped without saving this state. "
        f"Last good checkpoint: {last or 'none yet'}. Lower the learning rates (e.g. --set disc.lr=..., "
        f"--set ppo.learning_rate=...) or the reward scale, then start a new run (or --resume to retry).")


def over_seeds(fn, seeds: int):
    """fn over states with a leading seed axis: jax.vmap(fn), or for one seed fn itself on the
    squeezed state. Under vmap a lax.cond with a batched predicate runs both branches (TrainEnv's
    auto-resets, SAC's learning_starts), so a single seed keeps its conds real."""
    if seeds > 1:
        return jax.vmap(fn)
    return lambda s: jax.tree.map(lambda x: x[None], fn(jax.tree.map(lambda x: x[0], s)))


@functools.lru_cache(maxsize=4)
def _program(cfg: Config):
    """(experiment, algo, jitted init over seeds, jitted chunk of evaluations, jitted evaluator).

    Memoised per config: tracing the vmapped MJX step takes 15-30 s on 2 cores, and a resumed or
    repeated run in the same process (a notebook, the tests) needs exactly the same functions.
    Everything here follows from cfg alone (datasets are cached files, reset buffers use cfg.seed).
    """

    exp = setup(cfg, jax.random.split(jax.random.key(cfg.seed), 4)[0])
    if cfg.algo in ("bc", "bc_mix"):
        return exp, None, None, None, None, 0
    algo = irl.make(cfg, exp.env, exp.expert, exp.resets)
    # A run shorter than eval_every is one period of its own length, not rounded up to eval_every.
    per_eval = max(1, min(round(cfg.eval_every / algo.env_steps_per_iteration), algo.iterations))
    init = jax.jit(jax.vmap(algo.init))
    evaluator = jax.jit(jax.vmap(make_evaluator(exp.env, algo.network, cfg.eval_episodes)))

    step = over_seeds(algo.step, cfg.seeds)

    @jax.jit
    def chunk(states):
        return jax.lax.scan(lambda s, _: step(s), states, None, length=per_eval)

    return exp, algo, init, chunk, evaluator, per_eval


def train(cfg: Config, run_dir: Path, *, time_budget: float | None = None, progress: bool = True,
          logger: str = "jsonl") -> dict:
    """Runs (or resumes) the IRL loop of cfg in run_dir; returns the summary.

    time_budget: seconds of wall-clock for this call. After each evaluation, if running the next
    evaluation period (timed as the last one) would pass it, the run saves a checkpoint and stops
    (summary: finished false, stopped_by "time_budget"); `--resume` continues it bit for bit, and
    its wall-clock figures (metrics' time/wall_s, the summary's wall_clock_s and references_s) go on
    counting from the earlier calls' (setup of each call included).
    logger: "jsonl" (metrics.jsonl only) or "tensorboard" (also TensorBoard events, run_log.py).
    A period whose metrics or parameters are not finite ends the run: the periods before keep their
    rows, curve and summary (stopped_by "non_finite", the error), then the NonFiniteError is raised.
    """

    t_start = time.time()
    key = jax.random.key(cfg.seed)
    _, k_ref, k_init, k_eval = jax.random.split(key, 4)
    log.info("setting up %s on %s (%s preset): datasets, reset distribution ...", cfg.algo, cfg.env, cfg.preset)
    exp, algo, init, chunk, evaluator, per_eval = _program(cfg)
    ref_path = run_dir / "references.json"
    # The references (evaluations of pi*, the expert and random, and a BC fit) are not training:
    # time_to_target.py reports wall-clock with and without them.
    t_ref = time.time()
    if ref_path.exists():
        references = json.loads(ref_path.read_text())
    else:
        references = reference_returns(exp, k_ref, with_bc=cfg.algo not in ("bc", "bc_mix"))
        check_references(references, cfg)
        ref_path.write_text(json.dumps(references, indent=2))
    references_s = time.time() - t_ref
    wall_before = 0.0  # a resumed run's wall-clock up to its last saved evaluation

    stopped_by, error = "steps", None
    run_log = RunLog(run_dir, logger)
    if cfg.algo in ("bc", "bc_mix"):
        last = run_bc(cfg, exp, run_log, k_init)
        evals, total_steps, n_evals = [last], 0, 1
    else:
        n_evals = max(1, math.ceil(algo.iterations / per_eval))
        total_steps = n_evals * per_eval * algo.env_steps_per_iteration
        states = init(jax.random.split(k_init, cfg.seeds))

        ckpt_dir = run_dir / "checkpoints"
        done_evals, evals = 0, []
        latest = checkpoint.latest(ckpt_dir) if ckpt_dir.exists() else None
        if latest is not None:
            done_evals = checkpoint.step_of(latest)
            states = checkpoint.restore(latest, states)
            lines = (run_dir / "metrics.jsonl").read_text().splitlines()
            evals = [json.loads(line) for line in lines[:done_evals]]
            (run_dir / "metrics.jsonl").write_text("".join(line + "\n" for line in lines[:done_evals]))
            # A resumed run's times count all its calls: time/wall_s goes on from the last saved row,
            # and the references' time from the stopped call's summary (a killed call wrote none).
            wall_before = evals[-1].get("time/wall_s", 0.0) if evals else 0.0
            if (run_dir / "summary.json").exists():
                references_s += float(json.loads((run_dir / "summary.json").read_text()).get("references_s", 0.0))
        if done_evals < n_evals:
            log.info("training: %s env steps per seed in %d evaluation period%s%s; the next one includes compiling the "
                     "training program (minutes on a CPU; loaded from the cache when this config was compiled before)",
                     f"{total_steps:,}", n_evals, "" if n_evals == 1 else "s", f" ({done_evals} done)" if done_evals else "")
        bar = tqdm(total=total_steps, initial=done_evals * per_eval * algo.env_steps_per_iteration,
                   unit="step", unit_scale=True, disable=not progress, dynamic_ncols=True,
                   desc=f"{cfg.algo} {cfg.env}")
        for i in range(done_evals, n_evals):
            t0 = time.time()
            states, metrics = chunk(states)
            policies = jax.vmap(algo.policy)(states)
            try:
                check_finite(metrics, (policies, states.disc.params), i * per_eval, ckpt_dir)
            except NonFiniteError as err:  # the periods before keep their summary and curve; main() reports it
                stopped_by, error = "non_finite", err
                break
            ev = evaluator(policies, jax.random.split(jax.random.fold_in(k_eval, i), cfg.seeds))
            jax.block_until_ready(ev)
            elapsed = time.time() - t0
            row = _summarise(metrics)
            row["train/env_steps"] = int(np.asarray(states.solver.env_steps)[0])
            row.update({"eval/return": float(np.mean(ev["eval/return"])),
                        "eval/returns": _host(ev["eval/return"]),
                        "eval/success": float(np.mean(ev["eval/success"])),
                        "time/chunk_s": elapsed, "time/wall_s": wall_before + time.time() - t_start,
                        "time/env_steps_per_s": per_eval * algo.env_steps_per_iteration * cfg.seeds / elapsed})
            evals.append(row)
            run_log.write(row)
            save_learners(run_dir, algo.network, policies, {"env": cfg.env, "algo": cfg.algo, "seed": cfg.seed,
                                                           "env_steps": row["train/env_steps"]})
            out_of_time = (time_budget is not None and i + 1 < n_evals
                           and time.time() - t_start + elapsed > time_budget)
            if (i + 1) % cfg.checkpoint_every == 0 or i + 1 == n_evals or out_of_time:
                checkpoint.save(ckpt_dir, i + 1, states)
            bar.update(per_eval * algo.env_steps_per_iteration)
            bar.set_postfix({"return": f"{row['eval/return']:.1f}", "disc": f"{row.get('disc/loss', float('nan')):.3f}",
                             "sps": f"{row['time/env_steps_per_s']:.0f}"})
            if out_of_time:
                stopped_by = "time_budget"
                break
        bar.close()
        last = evals[-1] if evals else {}
    run_log.close()

    finished = cfg.algo in ("bc", "bc_mix") or len(evals) * 1 >= n_evals
    learning_curve(run_dir, references, f"{cfg.algo} on {cfg.env} ({cfg.preset} preset)")
    returns = last.get("eval/returns", [])
    summary = {
        "env": cfg.env, "algo": cfg.algo, "preset": cfg.preset, "solver": cfg.solver, "seeds": cfg.seeds,
        "finished": bool(finished), "stopped_by": "steps" if finished else stopped_by,
        "env_steps": last.get("train/env_steps", 0), "planned_env_steps": total_steps,
        "learner_return_mean": last.get("eval/return"), "learner_return_iqm": iqm(returns) if returns else None,
        "learner_return_se": standard_error(returns) if returns else None, "learner_returns": returns,
        "learner_success": last.get("eval/success"),
        "expert_return": references.get("expert"), "pi_star_return": references.get("pi*"),
        "bc_return": references.get("bc"), "random_return": references.get("random"),
        "wall_clock_s": wall_before + time.time() - t_start, "references_s": references_s, "device": jax.devices()[0].device_kind,
        "xla_flags": os.environ.get("XLA_FLAGS", ""),  # main() opts into guitar_jax/_xla_flags.py
    }
    if error is not None:
        summary["error"] = str(error)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    if error is not None:
        raise error
    return summary


def parse_args(argv):
    p = argparse.ArgumentParser(prog="python -m guitar_jax.run", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", help="learner env (default humanoid_long_thigh); see python -m guitar_jax.envs list")
    p.add_argument("--algo", help=f"one of {', '.join(ALGOS)} (default guitar); several, comma-separated "
                   "(guitar,mm,filter,bc), or all: a comparison run, the IRL ones in one program; a variant, "
                   "e.g. guitar@alpha=0.25, is one more member (an ablation: alpha, reset, reset_mode or rollin_actions)")
    p.add_argument("--preset", help="cpu (2 cores, ~20 min; the default), gpu (PPO on 4,096 envs, learner samples in the "
                   "PPO batch) or paper (the paper's SAC hyperparameters)")
    p.add_argument("--seeds", type=int, help="seeds, vmapped in one process")
    p.add_argument("--steps", type=int, help="solver env steps per seed (total_env_steps)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any config key, e.g. --set sac.batch_size=512 (--list-keys shows them)")
    p.add_argument("--resume", type=Path, metavar="RUN_DIR", help="continue a stopped run from its last checkpoint")
    p.add_argument("--out", type=Path, default=Path("runs"), help="parent folder of run folders (default runs/)")
    p.add_argument("--list-keys", action="store_true", help="print every --set key with its help line and exit")
    p.add_argument("--print-config", action="store_true", help="print the resolved config as JSON and exit")
    p.add_argument("--logger", choices=LOGGERS, default="jsonl",
                   help="metrics sink: jsonl (metrics.jsonl, the default) or tensorboard (also TensorBoard events "
                        "in RUN_DIR/tensorboard)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (logs only)")
    p.add_argument("--time-budget", type=float, metavar="SECONDS",
                   help="wall-clock limit: after an evaluation, stop with a checkpoint if the next period "
                        "(timed as the last) would pass it; resume with --resume")
    return p.parse_args(argv)


def _cli_overrides(args) -> dict:
    """--set, --seeds and --steps as config overrides."""
    overrides = parse_sets(args.set)
    if args.seeds is not None:
        overrides["seeds"] = args.seeds
    if args.steps is not None:
        overrides["total_env_steps"] = args.steps
    return overrides


def resolve(args) -> tuple[Config, Path]:
    overrides = _cli_overrides(args)
    if args.resume is not None:
        saved_path = args.resume / "config.json"
        if not saved_path.is_file():
            raise ConfigError(f"--resume {args.resume}: no config.json there; is it a run folder of guitar_jax.run?")
        try:
            raw = json.loads(saved_path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise ConfigError(f"--resume {args.resume}: config.json is not valid JSON ({err}); "
                              f"the run folder is damaged, start a new run") from None
        if not isinstance(raw, dict):
            raise ConfigError(f"--resume {args.resume}: config.json holds a JSON {type(raw).__name__}, not an object")
        saved = config_from_dict(raw, source=str(saved_path))
        asked = dict(env=args.env or saved.env, algo=args.algo or saved.algo, preset=args.preset or saved.preset)
        changed = {k: (getattr(saved, k), v) for k, v in asked.items() if getattr(saved, k) != v}
        if overrides:
            changed.update(diff(saved, apply_overrides(saved, overrides).validate()))
        if changed:
            lines = ", ".join(f"{k}: {a!r} -> {b!r}" for k, (a, b) in changed.items())
            raise ConfigError(f"--resume {args.resume}: the run was made with another config ({lines}); "
                              f"resume without those options, or start a new run with them")
        return saved, args.resume
    cfg = load_config(args.algo or "guitar", args.env or "humanoid_long_thigh", args.preset or "cpu", overrides)
    # The run records the concrete mode: its checkpoints hold that env-state layout (the pool's
    # pending states or none), so a resume on another backend restores the same one.
    return dataclasses.replace(cfg, auto_reset=auto_reset_mode(cfg)), None


class _StderrHandler(logging.StreamHandler):
    """Writes to whatever sys.stderr is at the time (pytest's capture, a redirected notebook)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _):
        pass


def show_stages() -> None:
    """The CLI's stage lines (datasets, references, compiling) on stderr, once per process: a first
    run on a fresh machine spends minutes before the first progress-bar step."""
    logger = logging.getLogger("guitar_jax")
    if not any(isinstance(h, _StderrHandler) for h in logger.handlers):
        handler = _StderrHandler()
        handler.setFormatter(logging.Formatter("%(asctime)s %(message)s", datefmt="%H:%M:%S"))
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)
        logger.propagate = False


def main(argv=None) -> int:
    prefer_eigen_dots()  # measured faster on CPU (guitar_jax/_xla_flags.py); before any JAX computation
    args = parse_args(sys.argv[1:] if argv is None else argv)
    show_stages()
    if args.list_keys:
        helps = key_help()
        width = max(map(len, helps))
        print("\n".join(f"{key:{width}s}  {line}" for key, line in helps.items()))
        return 0
    run_dir = made = None  # made: the run folder this call created, removed if it fails before any result

    def discard_unstarted():
        if made is not None and not (made / "metrics.jsonl").exists() and not (made / "checkpoints").exists():
            shutil.rmtree(made, ignore_errors=True)

    try:
        if args.time_budget is not None and not args.time_budget > 0:
            raise ConfigError(f"--time-budget must be a positive number of seconds, got {args.time_budget}")
        from guitar_jax import compare  # imports run.py's helpers: imported here, not at the top

        if compare.is_comparison(args):
            cfgs, run_dir = compare.resolve(args, _cli_overrides(args))
            if args.print_config:
                print(json.dumps({a: c.to_dict() for a, c in cfgs.items()}, indent=2))
                return 0
            if run_dir is None:
                run_dir = made = compare.new_comparison_dir(args.out, cfgs)
                (run_dir / "config.json").write_text(next(iter(cfgs.values())).to_json())
            _enable_compile_cache()
            print(f"run folder: {run_dir}", flush=True)
            summary = compare.train(cfgs, run_dir, time_budget=args.time_budget, progress=not args.no_progress,
                                    logger=args.logger)
            print((run_dir / "summary.md").read_text())
            return _report_stop(summary, run_dir)
        cfg, run_dir = resolve(args)
        if args.print_config:
            print(cfg.to_json())
            return 0
        if run_dir is None:
            run_dir = made = new_run_dir(args.out, cfg)
            (run_dir / "config.json").write_text(cfg.to_json())
        elif checkpoint.latest(run_dir / "checkpoints") is None and (run_dir / "metrics.jsonl").exists():
            # Killed before its first checkpoint: start over rather than append to those rows.
            (run_dir / "metrics.jsonl").unlink()
        _enable_compile_cache()
        print(f"run folder: {run_dir}", flush=True)
        summary = train(cfg, run_dir, time_budget=args.time_budget, progress=not args.no_progress,
                        logger=args.logger)
    except (ConfigError, OSError, ValueError, NonFiniteError, checkpoint.CheckpointError) as err:
        message = str(err)
        if isinstance(err, OSError) and not isinstance(err, FileNotFoundError):
            # A write into the run folder failed (disk full, permissions): say what to do next.
            discard_unstarted()
            cause = "the disk is full" if err.errno == errno.ENOSPC else "a write failed"
            resumable = run_dir is not None and run_dir.is_dir() and checkpoint.latest(run_dir / "checkpoints")
            message = (f"{err} ({cause}; run folder {run_dir}). Free disk space or fix the folder's permissions, "
                       + (f"then resume with --resume {run_dir}" if resumable else "then start the run again"))
        elif not isinstance(err, NonFiniteError):  # a diverged run keeps its folder to look into
            discard_unstarted()
        print(f"error: {message}", file=sys.stderr)
        return 2
    except BaseException:  # e.g. Ctrl-C while tracing: no empty run folder is left behind
        discard_unstarted()
        raise
    print(json.dumps(summary, indent=2))
    return _report_stop(summary, run_dir)


def _report_stop(summary: dict, run_dir: Path) -> int:
    if summary.get("stopped_by") == "time_budget":
        print(f"stopped at the time budget after {summary['env_steps']:,} of {summary['planned_env_steps']:,} env "
              f"steps per seed; continue with: python -m guitar_jax.run --resume {run_dir}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    # Through the guitar_jax.run module, not this __main__ copy: compare.py imports that one, and its
    # NonFiniteError must be the class main() catches.
    from guitar_jax import run as _run

    sys.exit(_run.main())
