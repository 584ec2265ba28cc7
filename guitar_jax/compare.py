"""A comparison run: several algorithms x seeds on one setting, the IRL ones in one jitted program.

    python -m guitar_jax.run --env ant_long_legs --algo guitar,mm,filter,bc,bc_mix --seeds 5
    python -m guitar_jax.run --env ant_long_legs --algo all --seeds 5      # every algorithm

MM, FILTER and GUITAR differ only in their reset distribution, so their (algorithm, seed) pairs
are the members of one `irl.make_sweep` program, vmapped and split over the visible devices;
member (algorithm, seed i) gets the keys the same pair gets run alone (`run.train`).
BC(pi_E) and BC(pi_E + pi_B) train offline, each in one vmapped program over its seeds, and once:
a resumed run keeps their results (ALGO/metrics.jsonl). An algorithm that cannot run on the
setting (FILTER under a body change) is reported with its reason, not run.

Run folder: config.json (the sweep's config, the first IRL algorithm's), comparison.json (the
algorithms and those not applicable, with why), references.json, ALGO/metrics.jsonl per algorithm,
checkpoints/ (the members' learner states; reset buffers are rebuilt from the config on resume),
curves.png (IQM and 95% stratified-bootstrap interval over seeds per algorithm, rliable),
summary.json and summary.md (one table).
"""

import dataclasses
import datetime
import json
import logging
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from tqdm.auto import tqdm

from guitar_jax import checkpoint, irl
from guitar_jax.irl import sweep as sweep_lib
from guitar_jax.config import ALGOS, Config, ConfigError, config_from_dict, diff, load_config
from guitar_jax.evaluate import iqm, make_evaluator, standard_error
from guitar_jax.experiment import reference_returns, setup
from guitar_jax.plots import comparison_curves
from guitar_jax.policy import save_learners
from guitar_jax.resets import Rollin
from guitar_jax.run import NonFiniteError, _host, _summarise, check_finite, check_references, fresh_folder, run_bc
from guitar_jax.run_log import RunLog
from guitar_jax.score_format import score_decimals, stat_decimals
from guitar_jax.stats import iqm_interval

log = logging.getLogger("guitar_jax.run")

BC_ALGOS = ("bc", "bc_mix")
# What the algorithms' own config files (configs/algos/*.toml) set, and the roll-in's action rule
# (sample or mode, a member's data in a sweep): the members may differ in these only.
MEMBER_KEYS = {"algo", "reset", "alpha", "reset_mode", "rollin_actions"}


# A variant of an IRL algorithm, "guitar@alpha=0.25", is one more member of the program (an
# ablation beside the algorithm itself); it may change only what a member may differ in.
VARIANT_KEYS = tuple(sorted(MEMBER_KEYS - {"algo"}))


def split_label(label: str) -> tuple[str, dict[str, str]]:
    """"guitar@alpha=0.25@reset=mix" -> ("guitar", {"alpha": "0.25", "reset": "mix"}); "mm" -> ("mm", {}).
    Raises ConfigError naming the fix for a bad key, a missing value or a variant of a BC baseline."""
    algo, *parts = [p.strip() for p in label.split("@")]
    variant = {}
    for part in parts:
        key, sep, value = (x.strip() for x in part.partition("="))
        if not sep or not key or not value:
            raise ConfigError(f"--algo {label!r}: a variant is ALGO@KEY=VALUE (e.g. guitar@alpha=0.25), got {part!r}")
        if key in variant:
            raise ConfigError(f"--algo {label!r}: {key} is set twice; give each key once")
        if key not in VARIANT_KEYS:
            raise ConfigError(f"--algo {label!r}: a variant may set only {', '.join(VARIANT_KEYS)} (what the "
                              f"members of one program may differ in); pass {key} to every algorithm with --set")
        variant[key] = value
    if variant and algo in BC_ALGOS:
        raise ConfigError(f"--algo {label!r}: {algo} trains no learner, so it has no variants; variants are "
                          f"of {', '.join(a for a in ALGOS if a not in BC_ALGOS)}")
    return algo, variant


def parse_algos(text: str) -> list[str]:
    """"guitar,mm" -> ["guitar", "mm"]; "all" -> every algorithm; a variant is written without
    spaces ("guitar @ alpha=0.25" -> "guitar@alpha=0.25", its folder's name). Raises ConfigError
    naming a bad one."""
    names = list(ALGOS) if text.strip() == "all" else [a.strip() for a in text.split(",") if a.strip()]
    split = [split_label(a) for a in names]
    names = [algo + "".join(f"@{k}={v}" for k, v in variant.items()) for algo, variant in split]
    bad = [a for a, (algo, _) in zip(names, split) if algo not in ALGOS]
    if bad or not names:
        raise ConfigError(f"--algo {text!r}: unknown algorithm(s) {', '.join(bad) or '(none given)'}; valid: "
                          f"{', '.join(ALGOS)}, a comma-separated list of them, or all; a variant is "
                          f"ALGO@KEY=VALUE with KEY one of {', '.join(VARIANT_KEYS)}")
    return list(dict.fromkeys(names))


def configs_for(algos: list[str], env: str, preset: str, overrides: dict) -> dict[str, Config]:
    """One config per algorithm or variant (its label the key); the IRL ones must differ only in
    their reset distribution. A variant's keys take precedence over `overrides`."""
    cfgs = {}
    for label in algos:
        algo, variant = split_label(label)
        cfgs[label] = sweep_lib.sweep_config(load_config(algo, env, preset, {**overrides, **variant}))
    check_sweepable(cfgs)
    return cfgs


def check_sweepable(cfgs: dict[str, Config]) -> None:
    """Raises ConfigError naming the keys where two IRL algorithms' configs differ beyond MEMBER_KEYS."""
    learners = [a for a in cfgs if a not in BC_ALGOS]
    for a in learners[1:]:
        other = set(diff(cfgs[learners[0]], cfgs[a])) - MEMBER_KEYS
        if other:
            raise ConfigError(f"--algo {learners[0]},{a}: their configs differ in {', '.join(sorted(other))} (not just "
                              f"the reset distribution), so they cannot share one program; run them one by one")


def is_comparison(args) -> bool:
    """Whether the CLI's arguments ask for a comparison run (or resume one)."""
    if args.resume is not None:
        return (Path(args.resume) / "comparison.json").is_file()
    return bool(args.algo) and ("," in args.algo or "@" in args.algo or args.algo.strip() == "all")


def resolve(args, overrides: dict) -> tuple[dict[str, Config], Path | None]:
    """({algo: Config}, the run folder to resume or None) of the CLI's arguments."""
    if args.resume is None:
        return configs_for(parse_algos(args.algo), args.env or "humanoid_long_thigh", args.preset or "cpu",
                           overrides), None
    if overrides or args.algo or args.env or args.preset:
        raise ConfigError(f"--resume {args.resume}: a comparison run resumes with its own configs; drop --algo, --env, "
                          "--preset, --seeds, --steps and --set")
    return load_comparison(args.resume), Path(args.resume)


def new_comparison_dir(out: Path, cfgs: dict[str, Config]) -> Path:
    """out/<date>-<env>-compare-s<seed>[-n], holding comparison.json with every algorithm's config."""
    cfg = next(iter(cfgs.values()))
    return write_comparison(fresh_folder(out, f"{datetime.date.today().isoformat()}-{cfg.env}-compare-s{cfg.seed}"),
                            cfgs)


def write_comparison(path: Path, cfgs: dict[str, Config]) -> Path:
    """path/comparison.json: the algorithms and every algorithm's config (what a resume reads)."""
    (path / "comparison.json").write_text(json.dumps({"algos": list(cfgs), "not_applicable": {},
                                                      "configs": {a: c.to_dict() for a, c in cfgs.items()}}, indent=2))
    return path


def load_comparison(path: Path) -> dict[str, Config]:
    """{algo: Config} of the comparison folder `path` (its comparison.json)."""
    saved = json.loads((Path(path) / "comparison.json").read_text())
    return {a: config_from_dict(c, source=f"{path}/comparison.json") for a, c in saved["configs"].items()}


def _experiments(cfgs: dict[str, Config]) -> tuple[dict, dict]:
    """({algo: Experiment} of the algorithms that can run, {algo: reason} of those that cannot)."""
    runs, skipped = {}, {}
    for algo, cfg in cfgs.items():
        try:  # the key run.train's program gives setup, so each member's reset buffer is its solo run's
            exp = setup(cfg, jax.random.split(jax.random.key(cfg.seed), 4)[0])
        except ConfigError as err:
            skipped[algo] = str(err)
            log.info("%s is not applicable on %s: %s", algo, cfg.env, err)
            continue
        runs[algo] = exp
    kinds = {a: isinstance(e.resets, Rollin) for a, e in runs.items() if a not in BC_ALGOS and e.resets is not None}
    if len(set(kinds.values())) > 1:
        rollin = ", ".join(a for a, k in kinds.items() if k)
        raise ConfigError(f"{rollin} reset{'s' if ',' not in rollin else ''} into BC roll-ins and "
                          f"{', '.join(a for a, k in kinds.items() if not k)} into fixed states: one comparison program "
                          f"holds one kind; pass --set reset_mode=state or reset_mode=bc_rollin for all, or run them apart")
    return runs, skipped


def _stats(returns) -> dict:
    returns = [float(r) for r in returns]
    point, lo, hi = iqm_interval(returns)
    return {"returns": returns, "mean": float(np.mean(returns)), "se": standard_error(returns),
            "iqm": point, "iqm_ci95": [lo, hi]}


def train(cfgs: dict[str, Config], run_dir: Path, *, time_budget: float | None = None, progress: bool = True,
          logger: str = "jsonl") -> dict:
    """Runs (or resumes) the comparison of `cfgs` ({algo: Config}) in run_dir; returns the summary."""
    t_start = time.time()
    runs, skipped = _experiments(cfgs)
    learners = [a for a in runs if a not in BC_ALGOS]
    base = cfgs[learners[0]] if learners else next(iter(cfgs.values()))
    _, k_ref, k_init, k_eval = jax.random.split(jax.random.key(base.seed), 4)
    first = runs[learners[0]] if learners else next(iter(runs.values()))
    record = json.loads((run_dir / "comparison.json").read_text())
    (run_dir / "comparison.json").write_text(json.dumps({**record, "not_applicable": skipped}, indent=2))
    ref_path = run_dir / "references.json"
    if ref_path.exists():
        references = json.loads(ref_path.read_text())
    else:
        references = reference_returns(first, k_ref, with_bc=True)
        check_references(references, base)
        ref_path.write_text(json.dumps(references, indent=2))

    finals = {}
    for algo in (a for a in runs if a in BC_ALGOS):
        finals[algo] = _stats(bc_returns(cfgs[algo], runs[algo], run_dir / algo, k_init, logger))

    trained = LearnerRun()
    if learners:
        trained = _train_learners(base, learners, runs, run_dir, k_init, k_eval, t_start, time_budget, progress, logger)
        finals.update(_learner_finals(trained, references))
    summary = _write_summary(run_dir, base, list(runs), trained, finals, skipped, references,
                             trained.wall_before + time.time() - t_start, [d.device_kind for d in jax.devices()])
    if trained.error is not None:  # the periods before it are in the table and curves; the run still fails
        raise trained.error
    return summary


def bc_returns(cfg: Config, exp, folder: Path, key, logger: str = "jsonl") -> list[float]:
    """A BC baseline's per-seed returns: those of folder/metrics.jsonl where an earlier call of the
    run wrote them, else trained and evaluated now (`run_bc`, which writes its one row at the end,
    so a row there is a finished baseline: a resume need not spend minutes retraining it)."""
    path = folder / "metrics.jsonl"
    kept = _logged_bc_returns(folder)
    if kept is not None:
        log.info("%s: kept from an earlier call (%s)", cfg.algo, path)
        return kept
    folder.mkdir(exist_ok=True)
    path.unlink(missing_ok=True)  # an empty file: RunLog appends
    bc_log = RunLog(folder, logger)
    try:
        return run_bc(cfg, exp, bc_log, key)["eval/returns"]
    finally:
        bc_log.close()


def _logged_bc_returns(folder: Path) -> list[float] | None:
    """A BC baseline's per-seed returns from its finished folder (run_bc's one row), else None."""
    path = folder / "metrics.jsonl"
    rows = [line for line in path.read_text().splitlines() if line.strip()] if path.is_file() else []
    return json.loads(rows[-1])["eval/returns"] if rows else None


def _learner_finals(trained: "LearnerRun", references: dict) -> dict:
    """{algo: final-return stats and env steps to 90% of pi*} of the IRL algorithms that evaluated."""
    return {a: {**_stats(last), "to_90pct_pi_star": to_fraction_of_pi_star(*trained.curves[a], references)}
            for a, last in trained.last.items() if last is not None}


def _write_summary(run_dir: Path, base: Config, algos: list, trained: "LearnerRun", finals: dict, skipped: dict,
                   references: dict, wall_clock_s: float, devices: list) -> dict:
    """curves.png, summary.json and summary.md of a comparison folder; returns the summary."""
    comparison_curves(run_dir, trained.curves, {a: finals[a] for a in finals if a in BC_ALGOS}, references,
                      f"{', '.join(algos)} on {base.env} ({base.preset} preset, {base.seeds} seeds)")
    summary = {"env": base.env, "preset": base.preset, "solver": base.solver, "seeds": base.seeds,
               "finished": trained.stopped_by == "steps", "stopped_by": trained.stopped_by, "env_steps": trained.env_steps,
               "planned_env_steps": trained.planned, "algorithms": finals, "not_applicable": skipped,
               "references": references, "wall_clock_s": wall_clock_s, "devices": devices}
    if trained.error is not None:
        summary["error"] = str(trained.error)
    resets = _physics_resets(run_dir, list(trained.curves), base.seeds)
    if resets:
        summary["physics_resets"] = resets
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    (run_dir / "summary.md").write_text(summary_table(summary))
    return summary


def summarise_folder(run_dir: Path, stopped_by: str, error: str | None = None, devices: list | None = None) -> dict:
    """curves.png, summary.json and summary.md from a comparison folder's files alone (comparison.json,
    references.json, ALGO/metrics.jsonl), for a run that ended before writing them: a process
    killed, or one that stopped on a NaN before its summary was written on the way out. stopped_by
    and error say why, devices which cards ran it. Returns the summary."""
    run_dir = Path(run_dir)
    saved = json.loads((run_dir / "comparison.json").read_text())
    cfgs, skipped = load_comparison(run_dir), saved.get("not_applicable", {})
    algos = [a for a in saved["algos"] if a not in skipped]
    learners = [a for a in algos if a not in BC_ALGOS]
    base = cfgs[learners[0]] if learners else cfgs[algos[0]]
    finals = {a: _stats(r) for a in algos if a in BC_ALGOS and (r := _logged_bc_returns(run_dir / a)) is not None}
    references = json.loads((run_dir / "references.json").read_text())
    curves, last, wall = _logged_periods(run_dir, learners, None)
    curves = _as_arrays(curves)
    per_iteration, iterations = irl.loop.iteration_size(base)
    _, n_evals, per_period = _schedule(base, per_iteration, iterations)
    trained = LearnerRun(stopped_by, n_evals * per_period, int(curves[learners[0]][0][-1]) if curves else 0,
                         curves, last, wall, error)
    finals.update(_learner_finals(trained, references))
    return _write_summary(run_dir, base, algos, trained, finals, skipped, references, wall, devices or [])


def _physics_resets(run_dir: Path, learners: list, seeds: int) -> dict:
    """{algo: solver env steps that MjxEnv.step's guard undid, over all seeds}, from the fraction each
    metrics.jsonl row logs (train/physics_reset_fraction, a mean over its period and seeds); {} for
    a folder whose rows predate it."""
    out = {}
    for a in learners:
        rows = [json.loads(line) for line in (run_dir / a / "metrics.jsonl").read_text().splitlines()]
        if not rows or "train/physics_reset_fraction" not in rows[0]:
            continue
        steps = [0] + [row["train/env_steps"] for row in rows]
        out[a] = round(sum(row["train/physics_reset_fraction"] * (b - e) * seeds
                           for row, e, b in zip(rows, steps, steps[1:])))
    return out


def _schedule(cfg: Config, per_iteration: int, iterations: int) -> tuple[int, int, int]:
    """(outer iterations per evaluation period, periods, env steps per period per learner)."""
    per_eval = max(1, min(round(cfg.eval_every / per_iteration), iterations))
    return per_eval, max(1, math.ceil(iterations / per_eval)), per_eval * per_iteration


def _logged_periods(run_dir: Path, learners: list, periods: int | None) -> tuple[dict, dict, float]:
    """The first `periods` (all: None) rows of each learner's metrics.jsonl: curves {algo: ([steps],
    [returns], [wall])}, last returns {algo: returns} and the wall-clock of the last row."""
    last, curves, wall = {}, {a: ([], [], []) for a in learners}, 0.0
    for a in learners:
        for row in map(json.loads, (run_dir / a / "metrics.jsonl").read_text().splitlines()[:periods]):
            for column, name in zip(curves[a], ("train/env_steps", "eval/returns", "time/wall_s")):
                column.append(row[name])
            last[a] = row["eval/returns"]
            wall = row["time/wall_s"]
    return curves, last, wall


def _as_arrays(curves: dict) -> dict:
    return {a: (np.asarray(s), np.asarray(r, np.float64).reshape(len(s), -1), np.asarray(w))
            for a, (s, r, w) in curves.items() if s}


@dataclasses.dataclass
class LearnerRun:
    """What `_train_learners` leaves: why it stopped ("steps", "time_budget" or "non_finite", with the
    error), env steps planned and done per learner, the curves {algo: (steps, returns, wall)}, the
    last returns per algorithm and the wall-clock of earlier calls."""
    stopped_by: str = "steps"
    planned: int = 0
    env_steps: int = 0
    curves: dict = dataclasses.field(default_factory=dict)
    last: dict = dataclasses.field(default_factory=dict)
    wall_before: float = 0.0
    error: NonFiniteError | None = None


def _train_learners(base, learners, runs, run_dir, k_init, k_eval, t_start, time_budget, progress,
                    logger) -> LearnerRun:
    """The IRL algorithms' members in one sweep program: evaluation periods, checkpoints, metrics.
    A period whose metrics or parameters are not finite ends it (`error`), the periods before kept."""
    seeds = base.seeds
    distributions = {a: (runs[a].resets, float(runs[a].cfg.alpha) if runs[a].resets is not None else 0.0)
                     for a in learners}
    members = sweep_lib.grid(distributions, jax.random.split(k_init, seeds))
    first = runs[learners[0]]
    sweep = irl.make_sweep(base, first.env, first.expert, members.resets, members.alphas)
    per_eval, n_evals, per_period = _schedule(base, sweep.env_steps_per_iteration, sweep.iterations)
    devices = jax.devices() if sweep.members % len(jax.devices()) == 0 else jax.devices()[:1]
    states = sweep_lib.init_sharded(sweep, members.keys, devices)
    chunk = sweep_lib.jit_sharded(lambda s: jax.lax.scan(lambda c, _: sweep.step(c), s, None, length=per_eval),
                                  devices, metrics_axis=1)
    evaluator = jax.jit(jax.vmap(make_evaluator(first.env, sweep.network, base.eval_episodes)))
    rows = {a: [i for i, (name, _) in enumerate(members.labels) if name == a] for a in learners}
    logs = {}
    for a in learners:
        (run_dir / a).mkdir(exist_ok=True)
        logs[a] = RunLog(run_dir / a, logger)

    ckpt_dir = run_dir / "checkpoints"
    latest = checkpoint.latest(ckpt_dir) if ckpt_dir.exists() else None
    done, last, curves, wall_before = 0, {}, {a: ([], [], []) for a in learners}, 0.0
    if latest is not None:  # the learner states only: the reset buffers are the config's, rebuilt above
        done = checkpoint.step_of(latest)
        states = states.replace(irl=checkpoint.restore(latest, states.irl))
        states = sweep_lib.shard_sweep(states, devices)
        for a in learners:
            kept = (run_dir / a / "metrics.jsonl").read_text().splitlines()[:done]
            (run_dir / a / "metrics.jsonl").write_text("".join(line + "\n" for line in kept))
        # a resumed run's wall-clock goes on from its earlier calls'
        curves, last, wall_before = _logged_periods(run_dir, learners, done)
    log.info("training %d learners (%s x %d seeds) in one program on %d device(s): %s env steps each in %d "
             "evaluation periods%s", sweep.members, ", ".join(learners), seeds, len(devices),
             f"{n_evals * per_period:,}", n_evals, f" ({done} done)" if done else "")
    bar = tqdm(total=n_evals * per_period, initial=done * per_period, unit="step", unit_scale=True,
               disable=not progress, dynamic_ncols=True, desc=f"{'+'.join(learners)} {base.env}")
    stopped_by, error = "steps", None
    member_names = [f"{name} seed {i}" for name, i in members.labels]
    for i in range(done, n_evals):
        t0 = time.time()
        states, metrics = chunk(states)
        policies = sweep.policy(states)
        try:
            check_finite(metrics, (policies, states.irl.disc.params), i * per_eval, ckpt_dir, member_names)
        except NonFiniteError as err:
            stopped_by, error = "non_finite", err
            break
        eval_keys = jnp.concatenate([jax.random.split(jax.random.fold_in(k_eval, i), seeds)] * len(learners))
        ev = jax.device_get(evaluator(policies, eval_keys))
        elapsed = time.time() - t0
        steps = int(np.asarray(states.irl.solver.env_steps)[0])
        for a, idx in rows.items():
            row = _summarise({k: np.asarray(v)[:, idx] for k, v in metrics.items()})
            returns = np.asarray(ev["eval/return"])[idx]
            row.update({"train/env_steps": steps, "eval/return": float(np.mean(returns)), "eval/returns": _host(returns),
                        "eval/success": float(np.mean(np.asarray(ev["eval/success"])[idx])), "time/chunk_s": elapsed,
                        "time/wall_s": wall_before + time.time() - t_start,
                        "time/env_steps_per_s": per_period * sweep.members / elapsed})
            logs[a].write(row)
            save_learners(run_dir / a, sweep.network, jax.tree.map(lambda x: x[np.asarray(idx)], policies),
                          {"env": base.env, "algo": a, "seed": base.seed, "env_steps": steps})
            for column, name in zip(curves[a], ("train/env_steps", "eval/returns", "time/wall_s")):
                column.append(row[name])
            last[a] = row["eval/returns"]
        out_of_time = time_budget is not None and i + 1 < n_evals and time.time() - t_start + elapsed > time_budget
        if (i + 1) % base.checkpoint_every == 0 or i + 1 == n_evals or out_of_time:
            checkpoint.save(ckpt_dir, i + 1, states.irl)
        bar.update(per_period)
        bar.set_postfix({a: f"{np.mean(last[a]):.1f}" for a in learners})
        if out_of_time:
            stopped_by = "time_budget"
            break
    bar.close()
    for a in learners:
        logs[a].close()
    curves = _as_arrays(curves)
    return LearnerRun(stopped_by, n_evals * per_period, (int(curves[learners[0]][0][-1]) if curves else 0), curves,
                      last, wall_before, error)


def to_fraction_of_pi_star(steps, returns, walls, references: dict, fraction: float = 0.9) -> dict | None:
    """The first evaluation whose IQM over seeds reaches `fraction` of pi*'s normalised score,
    (R - random) / (pi* - random): {"env_steps", "wall_s"} (wall_s: the shared program's wall-clock
    then, setup and compiles included), or None where it never does (or pi* is not above random)."""
    pi_star, random = references.get("pi*"), references.get("random")
    if pi_star is None or random is None or not pi_star > random:
        return None
    target = random + fraction * (pi_star - random)
    for step, scores, wall in zip(steps, returns, walls):
        if iqm(scores) >= target:
            return {"env_steps": int(step), "wall_s": float(wall)}
    return None


def summary_table(summary: dict) -> str:
    """summary.md: one row per algorithm, final ground-truth return over seeds."""
    refs = summary["references"]
    scores = [*refs.values(), *(r for s in summary["algorithms"].values() for r in s["returns"])]
    seed_dec, stat_dec = score_decimals(scores), stat_decimals(scores)
    lines = [f"# {summary['env']}: {summary['preset']} preset, {summary['seeds']} seeds, "
             f"{summary['env_steps']:,} env steps per learner{'' if summary['finished'] else ' (stopped early)'}", "",
             "| algorithm | IQM [95% CI] | mean +- s.e. | per seed | env steps to 90% of pi* | wall-clock then |",
             "| --- | --- | --- | --- | --- | --- |"]
    for algo, s in summary["algorithms"].items():
        lo, hi = s["iqm_ci95"]
        reached = s.get("to_90pct_pi_star")
        to_target = ("offline" if algo in BC_ALGOS else "not reached") if reached is None else \
            f"{reached['env_steps']:,} | {reached['wall_s'] / 60:.1f} min"
        lines.append(f"| {algo} | {s['iqm']:.{stat_dec}f} [{lo:.{stat_dec}f}, {hi:.{stat_dec}f}] | {s['mean']:.{stat_dec}f} +- {s['se']:.{stat_dec}f} | "
                     f"{', '.join(f'{r:.{seed_dec}f}' for r in s['returns'])} | {to_target}{' |' if reached is None else ''} |")
    for algo, why in summary["not_applicable"].items():
        lines.append(f"| {algo} | not applicable | {why.split(':')[0]} | | | |")
    shown = ", ".join(f"{k} {v:.{stat_dec}f}" for k, v in refs.items() if v is not None)
    cards = ", ".join(sorted(set(summary.get("devices", [])))) or "unknown"
    notes = []
    if "physics_resets" in summary:
        counts = ", ".join(f"{a} {n:,}" for a, n in summary["physics_resets"].items())
        notes.append(f"Physics guard (a blown-up step undone, its episode ended): {counts} env steps.")
    if summary.get("error"):
        notes.append(f"Stopped early: {summary['error']}")
    return "\n".join(lines + ["", f"References (ground-truth return on the learner env): {shown}.",
                               f"Wall-clock {summary['wall_clock_s'] / 60:.1f} min on {cards} (every call of the run).",
                               *notes, ""])
