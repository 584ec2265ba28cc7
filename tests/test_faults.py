"""Faults of a run: SIGKILL and resume, a kill during a checkpoint save, non-finite losses, determinism.

One small IRL problem (MM, PPO on 64 pointmass envs, 3 evaluations of 20k env steps) is run
uninterrupted in this process; everything else is compared with it. The SIGKILL test runs the real
CLI in subprocesses, started in a background thread once the in-process run is done, so that they
load its compiled programs from the shared XLA cache (see `_subprocess_env`) and run while the
other in-process tests do.
"""

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import jax
import numpy as np
import pytest
from cli_helpers import cli_error

from guitar_jax import checkpoint
from guitar_jax import run as run_lib
from guitar_jax.config import load_config
from guitar_jax.irl.loop import auto_reset_mode
from guitar_jax.paths import cache_dir

pytestmark = pytest.mark.slow

STEPS = 61_440
SETS = {"num_envs": 64, "disc_every": 10_240, "eval_every": 20_480, "eval_episodes": 16,
        "disc.batch_size": 512, "bc.steps": 500}
CLI = (["--env", "pointmass", "--algo", "mm", "--steps", str(STEPS)]
       + [a for k, v in SETS.items() for a in ("--set", f"{k}={v}")] + ["--no-progress"])
SUBPROCESS_TIMEOUT_S = 900
SAVE_DELAY_S = 120  # the killed-during-save process is killed long before a save of it could commit


def small_config():
    """The CLI's config: run.resolve records the concrete auto_reset mode in config.json."""
    cfg = load_config("mm", "pointmass", "cpu", {**SETS, "total_env_steps": STEPS})
    return dataclasses.replace(cfg, auto_reset=auto_reset_mode(cfg))


def rows(run_dir: Path) -> list[dict]:
    return [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]


def comparable(run_dir: Path) -> list[dict]:
    """metrics.jsonl without the wall-clock keys (time/...)."""
    return [{k: v for k, v in r.items() if not k.startswith("time/")} for r in rows(run_dir)]


def checkpoints(run_dir: Path) -> list[str]:
    return sorted(p.name for p in (run_dir / "checkpoints").iterdir() if p.name != "replay")  # replay: SAC segments


def _subprocess_env(tmp: Path) -> dict:
    """Environment of a CLI subprocess: its cache root (GUITAR_JAX_CACHE) is a temporary folder whose
    datasets/ is this machine's dataset cache, and its XLA cache (JAX_COMPILATION_CACHE_DIR, which
    run.main keeps) is this test session's, named by the same string: the folder's path is part of
    JAX's cache keys, so through a symlink the first subprocess recompiled everything (about 65 s on
    2 cores). The subprocess then neither collects data nor recompiles what this process compiled."""
    from guitar_jax.data import get_dataset

    get_dataset("pointmass_expert")  # built on first use, before a subprocess would race to build it
    root = tmp / "guitar_jax_cache"
    root.mkdir()
    xla = jax.config.jax_compilation_cache_dir or str(cache_dir() / "xla")
    Path(xla).mkdir(parents=True, exist_ok=True)
    (root / "datasets").symlink_to(cache_dir() / "datasets", target_is_directory=True)
    # The CLI opts into XLA's Eigen dots (gj.prefer_eigen_dots); this process, a library user, did
    # not. GUITAR_JAX_KEEP_XLA_FLAGS keeps both on one dot library, so their floats can agree.
    return {**os.environ, "GUITAR_JAX_CACHE": str(root), "JAX_COMPILATION_CACHE_DIR": xla,
            "JAX_PLATFORMS": "cpu", "GUITAR_JAX_KEEP_XLA_FLAGS": "1"}


class KilledAndResumed(threading.Thread):
    """`python -m guitar_jax.run ...` killed with SIGKILL once its first checkpoint exists; then
    `--resume RUN_DIR` killed with SIGKILL while orbax writes the second checkpoint (saves made slow
    by the GUITAR_JAX_TEST_SAVE_DELAY hook of guitar_jax.checkpoint, so that the kill lands before
    the commit); then `--resume RUN_DIR` to the end. All three in the background, one after the
    other."""

    def __init__(self, tmp: Path):
        super().__init__(daemon=True)
        self.tmp, self.env = tmp, _subprocess_env(tmp)
        self.error = None

    def _cmd(self, *args):
        return [sys.executable, "-m", "guitar_jax.run", *args]

    def run(self):
        try:
            self._run()
        except BaseException as err:  # reported by the test that joins this thread
            self.error = err

    def _run(self):
        out = self.tmp / "out"
        t0 = time.time()
        self.kill_rc, _ = self._kill_when(self._cmd(*CLI, "--out", str(out)), self.env, "killed.log",
                                          lambda: bool(list(out.glob("*/checkpoints/step_000000001"))),
                                          "its first checkpoint", poll_s=0.05)
        (self.run_dir,) = out.iterdir()
        self.first_s = time.time() - t0
        self.at_kill = {"checkpoints": checkpoints(self.run_dir), "rows": comparable(self.run_dir)}
        self._kill_during_save()
        t1 = time.time()
        self.resumed = subprocess.run(self._cmd("--resume", str(self.run_dir), "--no-progress"), env=self.env,
                                      capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT_S)
        self.resume_s = time.time() - t1

    def _kill_when(self, cmd, env, log_name, ready, what, poll_s):
        """Starts cmd, SIGKILLs it as soon as ready() holds (polled every poll_s); (returncode, seconds)."""
        log = open(self.tmp / log_name, "wb")
        t0 = time.time()
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
        try:
            while not ready():
                if proc.poll() is not None:
                    raise RuntimeError(f"the run ended (rc {proc.returncode}) before {what}; see {self.tmp / log_name}")
                if time.time() - t0 > SUBPROCESS_TIMEOUT_S:
                    raise TimeoutError(f"not {what} in time")
                time.sleep(poll_s)
            proc.send_signal(signal.SIGKILL)
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            log.close()
        return proc.returncode, time.time() - t0

    def _kill_during_save(self):
        """`--resume`, SIGKILLed as soon as orbax's temporary folder of step 2 holds array data
        (polled every millisecond; the folder itself appears a few ms earlier, empty); each save of
        that process sleeps SAVE_DELAY_S before its commit, so the kill comes before it."""
        ckpt_dir = self.run_dir / "checkpoints"
        tmp_name = "step_000000002" + checkpoint._TMP
        assert not [n for n in os.listdir(ckpt_dir) if n.startswith(tmp_name)], os.listdir(ckpt_dir)

        def writing() -> bool:
            try:
                return any(f.is_file() for n in os.listdir(ckpt_dir) if n.startswith(tmp_name)
                           for f in (ckpt_dir / n).glob("**/d/*"))
            except FileNotFoundError:  # a folder that went away while listed
                return False

        env = {**self.env, checkpoint.SAVE_DELAY_ENV: str(SAVE_DELAY_S)}
        self.save_kill_rc, self.save_kill_s = self._kill_when(
            self._cmd("--resume", str(self.run_dir), "--no-progress"), env, "killed_during_save.log", writing,
            "it saved step 2", poll_s=0.001)
        (tmp,) = [ckpt_dir / n for n in os.listdir(ckpt_dir) if n.startswith(tmp_name)]
        self.during_save = {"checkpoints": checkpoints(self.run_dir), "rows": comparable(self.run_dir),
                            "tmp_files": sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*")),
                            "latest": checkpoint.latest(ckpt_dir).name}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The reference: run.train of the CLI's config in a fresh run folder, in this process."""
    cfg = small_config()
    run_dir = tmp_path_factory.mktemp("uninterrupted")
    (run_dir / "config.json").write_text(cfg.to_json())
    summary = run_lib.train(cfg, run_dir, progress=False)
    assert summary["finished"]
    return cfg, run_dir


@pytest.fixture(scope="module")
def killed_run(uninterrupted, tmp_path_factory):
    """Started once this process has compiled the run's programs (the subprocesses load them from
    the shared XLA cache), running while the in-process tests run; join it before use."""
    job = KilledAndResumed(tmp_path_factory.mktemp("killed"))
    job.start()
    yield job
    job.join(timeout=SUBPROCESS_TIMEOUT_S)


@pytest.fixture
def in_process_main(monkeypatch):
    """run.main without its switch of this session's XLA cache folder."""
    monkeypatch.setattr(run_lib, "_enable_compile_cache", lambda: None)
    return run_lib.main


def killed_during_save(src: Path, dst: Path) -> Path:
    """A copy of a finished run as a kill during the save of step 2 leaves it: step_000000001
    complete, orbax's temporary folder of step 2 half-written, 2 metrics rows."""
    shutil.copytree(src, dst)
    for name in ("step_000000002", "step_000000003"):
        shutil.rmtree(dst / "checkpoints" / name)
    for name in ("summary.json", "curves.png"):
        (dst / name).unlink(missing_ok=True)
    tmp = dst / "checkpoints" / "step_000000002.orbax-checkpoint-tmp-123"
    shutil.copytree(src / "checkpoints" / "step_000000002", tmp)
    (tmp / "_METADATA").write_bytes(b"\x00junk, cut off by SIGKILL")
    (tmp / "ocdbt.process_0").rename(tmp / "ocdbt.process_0.partial")
    lines = (dst / "metrics.jsonl").read_text().splitlines()
    (dst / "metrics.jsonl").write_text("".join(line + "\n" for line in lines[:2]))
    return dst


# ------------------------------------------------------------------------------------ determinism


def test_same_seed_and_config_give_identical_metrics_in_process(uninterrupted, killed_run, tmp_path):
    """Two run.train calls of one config in one process write identical metrics (bit for bit);
    the fresh-process half of this claim is test_sigkill_then_resume_equals_uninterrupted."""
    cfg, first = uninterrupted
    second = tmp_path / "second"
    second.mkdir()
    (second / "config.json").write_text(cfg.to_json())
    shutil.copy(first / "references.json", second)  # the reference returns are not under test here
    run_lib.train(cfg, second, progress=False)
    assert len(comparable(first)) == 3
    assert comparable(second) == comparable(first)


def test_time_budget_stop_then_resume_in_process_equals_uninterrupted(uninterrupted, tmp_path):
    """run.train stopped by its time budget after its first evaluation (--time-budget), then
    `--resume`d, writes the uninterrupted run's metrics and every run-folder file."""
    cfg, whole = uninterrupted
    parts = tmp_path / "parts"
    parts.mkdir()
    (parts / "config.json").write_text(cfg.to_json())
    cut = run_lib.train(cfg, parts, time_budget=1e-6, progress=False)
    assert (cut["finished"], cut["stopped_by"]) == (False, "time_budget")
    assert len(rows(parts)) == 1 and checkpoints(parts) == ["step_000000001"]
    resumed_cfg, run_dir = run_lib.resolve(run_lib.parse_args(["--resume", str(parts)]))
    assert resumed_cfg == cfg and run_dir == parts
    done = run_lib.train(resumed_cfg, parts, progress=False)
    assert done["finished"]
    # The wall-clock goes on from the stopped call's: rows increase, the references' time is kept.
    walls = [r["time/wall_s"] for r in rows(parts)]
    assert walls == sorted(walls) and done["wall_clock_s"] >= walls[-1]
    assert done["references_s"] >= cut["references_s"] > 0
    a, b = comparable(whole), comparable(parts)
    assert len(a) == len(b) == 3
    for ra, rb in zip(a, b):
        assert ra.keys() == rb.keys()
        for k in ra:
            np.testing.assert_allclose(ra[k], rb[k], rtol=1e-5, atol=1e-6, err_msg=k)
    for name in ("summary.json", "curves.png", "references.json", "config.json"):
        assert (parts / name).is_file()


# ------------------------------------------------------------------------------------ kill during save


def test_kill_during_checkpoint_save_is_ignored_on_resume(uninterrupted, tmp_path, in_process_main, capsys):
    _, whole = uninterrupted
    run_dir = killed_during_save(whole, tmp_path / "run")
    assert checkpoint.latest(run_dir / "checkpoints").name == "step_000000001"  # the temporary folder is no step
    assert in_process_main(["--resume", str(run_dir), "--no-progress"]) == 0, capsys.readouterr().err
    assert comparable(run_dir) == comparable(whole)
    # the leftover was removed by the next save; nothing half-written remains
    assert checkpoints(run_dir) == ["step_000000001", "step_000000002", "step_000000003"]
    assert json.loads((run_dir / "summary.json").read_text())["finished"]


# ------------------------------------------------------------------------------------ numerical faults


def test_check_finite_names_the_key_the_iteration_and_the_last_checkpoint(tmp_path):
    params = {"w": np.ones((2, 3), np.float32)}
    ok = {"disc/loss": np.zeros((4, 2), np.float32), "train/episode_return": np.full((4, 2), np.nan)}
    run_lib.check_finite(ok, params, 8, tmp_path)  # NaN where no episode ended is allowed
    bad = {"disc/loss": np.zeros((4, 2), np.float32), "train/policy_loss": np.zeros((4, 2), np.float32)}
    bad["train/policy_loss"][2, 1] = np.nan  # iteration 2 (0-based) of this chunk, seed 1
    bad["disc/loss"][3, 0] = np.inf  # later: the first non-finite quantity is named
    with pytest.raises(run_lib.NonFiniteError) as err:
        run_lib.check_finite(bad, params, 0, tmp_path / "checkpoints")
    msg = str(err.value)
    assert "train/policy_loss" in msg and "at outer iteration 3" in msg and "Last good checkpoint: none yet" in msg
    saved = checkpoint.save(tmp_path / "checkpoints", 4, params)
    with pytest.raises(run_lib.NonFiniteError, match="at outer iteration 11") as err:
        run_lib.check_finite(bad, params, 8, tmp_path / "checkpoints")
    assert str(saved) in str(err.value)
    with pytest.raises(run_lib.NonFiniteError, match=r"parameter \['w'\].*in outer iterations 9-12"):
        run_lib.check_finite(ok, {"w": np.array([1.0, np.inf])}, 8, tmp_path / "checkpoints")


def test_sac_placeholders_before_learning_starts_are_not_a_fault(tmp_path):
    # SAC reports NaN update metrics until its first gradient step; with the paper's settings
    # (learning_starts = disc_every = 10,000) the whole first outer iteration is such.
    params = {"w": np.ones((2, 3), np.float32)}
    m = {"train/critic_loss": np.full((3, 2), np.nan, np.float32), "disc/loss": np.zeros((3, 2), np.float32),
         "train/grad_steps": np.zeros((3, 2), np.float32)}
    m["train/critic_loss"][2] = 1.0
    m["train/grad_steps"][2] = 64.0
    run_lib.check_finite(m, params, 0, tmp_path)
    m["train/critic_loss"][2, 1] = np.nan  # after updates began: a real fault
    with pytest.raises(run_lib.NonFiniteError, match="train/critic_loss.*at outer iteration 3"):
        run_lib.check_finite(m, params, 0, tmp_path)
    m["train/critic_loss"][2, 1] = 1.0
    m["disc/loss"][0, 0] = np.nan  # the exemption is only for the solver's placeholders
    with pytest.raises(run_lib.NonFiniteError, match="disc/loss.*at outer iteration 1"):
        run_lib.check_finite(m, params, 0, tmp_path)


def test_diverging_run_stops_naming_the_iteration_and_keeps_its_checkpoint(uninterrupted, tmp_path, monkeypatch,
                                                                           in_process_main, capsys):
    """The discriminator's weights blow up (x1e30) before the second evaluation chunk: the real
    program computes inf/NaN losses from them, and the run stops with the iteration and the last
    good checkpoint, which restores."""
    cfg, whole = uninterrupted
    run_dir = killed_during_save(whole, tmp_path / "run")
    real = run_lib._program

    def diverging(c):
        exp, algo, init, chunk, evaluator, per_eval = real(c)

        def blown_up(states):
            disc = states.disc.replace(params=jax.tree.map(lambda p: p * 1e30, states.disc.params))
            return chunk(states.replace(disc=disc))

        return exp, algo, init, blown_up, evaluator, per_eval

    monkeypatch.setattr(run_lib, "_program", diverging)
    assert in_process_main(["--resume", str(run_dir), "--no-progress"]) == 2
    err = capsys.readouterr().err
    step_1 = run_dir.resolve() / "checkpoints" / "step_000000001"
    assert "became non-finite (NaN or inf) at outer iteration 3" in cli_error(err), err
    assert f"Last good checkpoint: {step_1}" in err
    assert len(rows(run_dir)) == 1  # the diverged chunk wrote no row ...
    summary = json.loads((run_dir / "summary.json").read_text())  # ... but the periods before have their summary
    assert summary["stopped_by"] == "non_finite" and not summary["finished"] and "outer iteration 3" in summary["error"]
    assert (run_dir / "curves.png").is_file()
    assert checkpoints(run_dir) == ["step_000000001", "step_000000002.orbax-checkpoint-tmp-123"]  # ... nor a step
    _, algo, init, *_ = real(cfg)
    template = init(jax.random.split(jax.random.key(0), cfg.seeds))
    state = checkpoint.restore(step_1, template)
    reference = checkpoint.restore(whole / "checkpoints" / "step_000000001", template)
    for a, b in zip(jax.tree.leaves(state), jax.tree.leaves(reference)):
        a, b = checkpoint._raw(a), checkpoint._raw(b)
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree.leaves(state.disc.params))


# ------------------------------------------------------------------------------------ SIGKILL


def joined(killed_run) -> KilledAndResumed:
    killed_run.join(timeout=SUBPROCESS_TIMEOUT_S)
    assert not killed_run.is_alive(), "the subprocess runs took too long"
    if killed_run.error is not None:
        raise killed_run.error
    return killed_run


def test_sigkill_then_resume_equals_uninterrupted(killed_run, uninterrupted):
    """The CLI killed by SIGKILL after its first checkpoint, then resumed (once killed again during
    a save, see the next test, then to the end) writes the metrics of the uninterrupted run, bit
    for bit; the CLI processes are fresh ones, so this also shows that a fresh process computes
    what this one did (determinism across processes)."""
    cfg, whole = uninterrupted
    killed_run = joined(killed_run)
    assert killed_run.kill_rc == -signal.SIGKILL
    at_kill = killed_run.at_kill
    assert "step_000000001" in at_kill["checkpoints"] and "step_000000003" not in at_kill["checkpoints"]
    assert 1 <= len(at_kill["rows"]) <= 2
    assert at_kill["rows"] == comparable(whole)[:len(at_kill["rows"])]  # the killed process's own rows
    resumed = killed_run.resumed
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    run_dir = killed_run.run_dir
    assert json.loads((run_dir / "config.json").read_text()) == json.loads(cfg.to_json())
    assert comparable(run_dir) == comparable(whole)
    assert checkpoints(run_dir) == ["step_000000001", "step_000000002", "step_000000003"]
    assert json.loads((run_dir / "summary.json").read_text())["finished"]
    # A user sees each stage before the first progress-bar step: the first CLI process computed the
    # references, the resumed one read them back.
    first_log = (killed_run.tmp / "killed.log").read_text()
    for stage in ("setting up mm on pointmass (cpu preset)", "reference returns on pointmass: random, expert",
                  "reference returns: random ", f"training: {STEPS:,} env steps per seed in 3 evaluation periods"):
        assert stage in first_log, first_log[-3000:]
    assert "reference returns" not in resumed.stderr and "training: " in resumed.stderr, resumed.stderr[-3000:]
    print(f"subprocess: first checkpoint after {killed_run.first_s:.0f} s, resume took {killed_run.resume_s:.0f} s")


def test_sigkill_during_a_checkpoint_save_then_resume_equals_uninterrupted(killed_run, uninterrupted):
    """A real SIGKILL while orbax writes step 2: the resumed CLI process of the test above is
    killed as soon as the temporary folder of step 2 holds array data. Its half-written folder is no
    checkpoint (no commit marker; `latest` is step 1), and the next `--resume` finishes with the
    uninterrupted run's metrics, bit for bit, and removes the leftover."""
    _, whole = uninterrupted
    killed_run = joined(killed_run)
    assert killed_run.save_kill_rc == -signal.SIGKILL
    at_kill = killed_run.during_save
    (tmp,) = [n for n in at_kill["checkpoints"] if n != "step_000000001"]
    assert tmp.startswith("step_000000002" + checkpoint._TMP), at_kill["checkpoints"]
    assert [f for f in at_kill["tmp_files"] if "d/" in f], at_kill["tmp_files"]  # array data was being written
    assert "commit_success.txt" not in at_kill["tmp_files"]  # killed before orbax's commit
    assert at_kill["latest"] == "step_000000001"
    assert at_kill["rows"] == comparable(whole)[:2]  # row 2 is written before the save of step 2
    resumed = killed_run.resumed
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert comparable(killed_run.run_dir) == comparable(whole)
    assert checkpoints(killed_run.run_dir) == ["step_000000001", "step_000000002", "step_000000003"]
    print(f"killed during the save of step 2 after {killed_run.save_kill_s:.0f} s "
          f"(temporary folder: {at_kill['tmp_files']})")


# ------------------------------------------------------------------------------------ SAC replay in checkpoints

SAC_SETS = {"solver": "sac", "num_envs": 16, "disc_every": 1_024, "eval_every": 2_048, "eval_episodes": 8,
            "disc.batch_size": 256, "bc.steps": 500, "sac.buffer_size": 3_000, "sac.learning_starts": 1_024,
            "sac.train_freq": 4, "sac.grad_steps": 4, "sac.batch_size": 64, "sac.hidden": "[32, 32]",
            "seeds": 2, "total_env_steps": 6_144}


def test_sac_resume_from_incremental_replay_checkpoints_equals_uninterrupted(tmp_path):
    """A SAC run (2 seeds, a 3,000-row replay that wraps within the run) stopped after its first
    evaluation and resumed from a checkpoint whose replay was saved as segments of the rows new
    since the last save writes the uninterrupted run's metrics; its replay files hold no row twice
    over what one buffer per seed needs."""
    from guitar_jax.config import apply_overrides

    cfg = dataclasses.replace(apply_overrides(load_config("mm", "pointmass", "cpu"), SAC_SETS).validate(),
                              auto_reset="chunks")
    dirs = {}
    for name in ("whole", "parts"):
        dirs[name] = tmp_path / name
        dirs[name].mkdir()
        (dirs[name] / "config.json").write_text(cfg.to_json())
    run_lib.train(cfg, dirs["whole"], progress=False)
    shutil.copy(dirs["whole"] / "references.json", dirs["parts"])  # the references are not under test here
    cut = run_lib.train(cfg, dirs["parts"], time_budget=1e-6, progress=False)
    assert cut["stopped_by"] == "time_budget" and checkpoints(dirs["parts"]) == ["step_000000001"]
    run_lib.train(cfg, dirs["parts"], progress=False)
    assert comparable(dirs["parts"]) == comparable(dirs["whole"]) and len(comparable(dirs["whole"])) == 3
    # Per seed 3,000 rows of obs (pointmass: 4) would be 2 * 3000 * 4 floats; segments of all three
    # checkpoints together hold at most the rows inserted over the run (6,144 per seed).
    obs_rows = sum(np.load(p).shape[1] for p in (dirs["whole"] / "checkpoints" / "replay").glob("*-000.npy"))
    assert 6_000 <= obs_rows <= 6_144  # the rows of all saves: >= one full ring per seed, <= all inserted
