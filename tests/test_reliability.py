"""Bad input: one test per row of the "Bad input inventory" of docs/reliability.md.

Each test goes through what a user runs (`python -m guitar_jax.run` as `run.main`, or the
dataset CLI) where that is cheap, and checks the error text, the exit code and that no run
folder is left behind. Checkpoint and disk faults are tested on small states (no training).
"""

import dataclasses
import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from cli_helpers import cli_error

import guitar_jax as gj
from guitar_jax import checkpoint
from guitar_jax import run as run_lib
from guitar_jax.config import load_config

ENOSPC = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
BASE = ["--env", "pointmass", "--algo", "mm", "--no-progress"]


@pytest.fixture
def cli(monkeypatch, tmp_path, capsys):
    """run.main(argv + --out OUT) -> (exit code, stderr, OUT).

    The program of a config is not memoised here (each call reads its datasets again), and the
    session's XLA cache folder is left alone."""
    monkeypatch.setattr(run_lib, "_enable_compile_cache", lambda: None)
    monkeypatch.setattr(run_lib, "_program", run_lib._program.__wrapped__)
    def call(*argv, out=tmp_path / "runs"):
        capsys.readouterr()
        rc = run_lib.main([*argv, "--out", str(out)])
        return rc, capsys.readouterr().err, out

    return call


def nothing_left(out: Path) -> bool:
    return not out.exists() or not any(out.iterdir())


def refused(cli, *argv, expect: str):
    rc, err, out = cli(*argv)
    assert rc == 2, err
    assert expect in cli_error(err), err
    assert nothing_left(out), list(out.rglob("*"))
    return err


# ------------------------------------------------------------------------------------ names


def test_unknown_env_lists_the_valid_envs(cli):
    err = refused(cli, "--env", "pointmas", expect="env 'pointmas' is unknown; valid envs:")
    assert "pointmass" in err and "humanoid_long_thigh" in err


def test_unknown_algo_lists_the_valid_algos(cli):
    refused(cli, "--env", "pointmass", "--algo", "gail", expect="algo 'gail' is unknown; valid values: guitar, filter, mm, bc, bc_mix")


def test_unknown_preset_lists_the_valid_presets(cli):
    refused(cli, "--env", "pointmass", "--preset", "tpu", expect="preset 'tpu' is unknown; valid presets: cpu")


def test_unknown_dataset_setting_lists_the_valid_settings(cli):
    err = refused(cli, *BASE, "--set", "expert_data=pointmass_expret", expect="unknown dataset setting 'pointmass_expret'")
    assert "valid settings: pointmass_expert" in err


def test_env_without_an_irl_setting_names_the_settings(cli):
    # antmaze_umaze is a training env (of antmaze_time's policies), not an IRL setting.
    err = refused(cli, "--env", "antmaze_umaze", expect="env 'antmaze_umaze' has no IRL setting")
    assert "setting antmaze_time" in err and "the settings are: ant, ant_long_legs, antmaze_block" in err


def test_a_setting_whose_policy_is_missing_is_refused_before_any_collection(cli, monkeypatch, tmp_path):
    # The block maze with its expert shipped but not pi*: the error comes before the expert's
    # 100,000 transitions are collected, not minutes later.
    import shutil

    from guitar_jax.data import collection

    params = tmp_path / "params"
    params.mkdir()
    for suffix in (".msgpack", ".json"):
        shutil.copy(collection.EXPERTS_DIR / f"antmaze_block_expert{suffix}", params)
    monkeypatch.setattr(collection, "EXPERTS_DIR", params)
    monkeypatch.setattr(collection, "collect", lambda *a, **k: pytest.fail("collected data before the check"))
    err = refused(cli, "--env", "antmaze_block", expect="policy 'antmaze_block' not found")
    assert "Shipped experts: antmaze_block_expert" in err
    assert "python -m guitar_jax.experts.train antmaze_block`" in err


# ------------------------------------------------------------------------------------ config values


def test_alpha_outside_unit_interval_is_refused(cli):
    for value in ("1.5", "-0.1", "NaN", "Infinity"):
        refused(cli, *BASE, "--set", f"alpha={value}", expect="alpha must lie in [0, 1]")
    refused(cli, *BASE, "--set", "alpha=nan", expect="alpha must be a number, got 'nan'")


def test_non_positive_sizes_are_refused(cli):
    for key, value, expect in (("num_envs", "0", "num_envs must be > 0, got 0"),
                               ("eval_episodes", "-3", "eval_episodes must be > 0, got -3"),
                               ("disc.batch_size", "0", "disc.batch_size must be a positive int, got 0"),
                               ("ppo.num_minibatches", "0", "ppo.num_minibatches must be > 0"),
                               ("bc.steps", "-1", "bc.steps must be a positive int, got -1")):
        refused(cli, *BASE, "--set", f"{key}={value}", expect=expect)
    refused(cli, *BASE, "--steps", "0", expect="total_env_steps must be > 0")


def test_errors_of_section_values_name_the_section(cli):
    """disc.* and bc.* are checked by their sections' own dataclasses, which know no section
    name; the message names the key as it was given."""
    for key, value, expect in (("disc.batch_size", "0", "error: --set: disc.batch_size must be a positive int, got 0"),
                               ("disc.gp_coef", "-1", "disc.gp_coef must be >= 0, got -1.0"),
                               ("disc.lr_final_fraction", "2", "disc.lr_final_fraction must be in [0, 1], got 2.0"),
                               ("disc.batch_size", "abc", "disc.batch_size must be an integer, got 'abc'"),
                               ("bc.steps", "-1", "error: --set: bc.steps must be a positive int, got -1"),
                               ("bc.action_eps", "2", "bc.action_eps must be in (0, 1), got 2.0"),
                               ("ppo.gamma", "0", "ppo.gamma must be in (0, 1], got 0.0"),
                               ("sac.tau", "2", "sac.tau must be in (0, 1], got 2.0")):
        err = refused(cli, *BASE, "--set", f"{key}={value}", expect=expect)
        assert "PPOConfig" not in err and "SACConfig" not in err


def test_single_number_for_hidden_widths_shows_the_list_syntax(cli):
    """disc.hidden=64 could mean one layer of 64 or the default two: refused, with both spellings."""
    refused(cli, *BASE, "--set", "disc.hidden=64",
            expect="disc.hidden is a list of hidden-layer widths, got the single number 64; write "
                   "disc.hidden=[64,64] for two hidden layers of 64, or disc.hidden=[64] for one")
    refused(cli, *BASE, "--set", "ppo.policy_hidden=32", expect="ppo.policy_hidden=[32,32] for two hidden layers")
    refused(cli, *BASE, "--set", "bc.hidden=2.5", expect="bc.hidden is a list of hidden-layer widths (positive integers), got 2.5")
    for given, hidden in (("[64]", (64,)), ("64,64", (64, 64)), ("[64,32]", (64, 32))):
        assert load_config("mm", "pointmass", "cpu", {"disc.hidden": given}).disc.hidden == hidden


def test_lists_of_integers_are_checked_and_features_take_a_list(cli):
    """Widths and obs indices must be integers (64.7 was truncated to 64); disc.features, whose
    default is a name, takes a JSON list on the command line too (it was read as the text '[0]')."""
    refused(cli, *BASE, "--set", "disc.hidden=[64.7]", expect="error: disc.hidden must be a list of integers, got [64.7]")
    refused(cli, *BASE, "--set", "sac.hidden=[256,0]", expect="error: sac.hidden widths must be positive integers, got [256, 0]")
    refused(cli, *BASE, "--set", "disc.features=[0.5]", expect="disc.features must be a list of integers, got [0.5]")
    refused(cli, *BASE, "--set", "disc.features=[0", expect="disc.features must be a name or a JSON list such as [0, 1], got '[0'")
    assert load_config("mm", "pointmass", "cpu", {"disc.features": "[0]"}).disc.features == (0,)
    assert load_config("mm", "pointmass", "cpu", {"disc.features": "state"}).disc.features == "state"


def test_learning_rates_must_be_positive_and_finite(cli):
    for key in ("ppo.learning_rate", "sac.learning_rate", "disc.lr", "bc.lr"):
        for value in ("0", "-1", "NaN", "Infinity"):
            refused(cli, *BASE, "--set", f"{key}={value}", expect=f"{key} must be > 0 and finite, got ")
    refused(cli, *BASE, "--set", "ppo.learning_rate=-1", expect="error: ppo.learning_rate must be > 0 and finite, got -1.0")
    assert load_config("mm", "pointmass", "cpu", {"disc.lr": "1e30"}).disc.lr == 1e30  # finite: may diverge, is allowed


def test_time_budget_must_be_positive(cli):
    for value in ("0", "-5", "nan"):
        refused(cli, *BASE, "--time-budget", value, expect="error: --time-budget must be a positive number of seconds")


def test_value_of_the_wrong_type_is_refused(cli):
    refused(cli, *BASE, "--set", "num_envs=abc", expect="num_envs must be an integer, got 'abc'")
    refused(cli, *BASE, "--set", "num_envs=2.5", expect="num_envs must be an integer, got 2.5")
    refused(cli, *BASE, "--set", "alpha=half", expect="alpha must be a number, got 'half'")
    refused(cli, *BASE, "--set", "ppo.normalize_observations=1", expect="must be true or false")


def test_unknown_set_key_names_the_valid_keys(cli):
    err = refused(cli, *BASE, "--set", "sac.batchsize=3", expect="--set: unknown key 'sac.batchsize'; valid keys:")
    assert "sac.batch_size" in err and "num_envs" in err
    refused(cli, *BASE, "--set", "num_envs.x=3", expect="'num_envs' has no sub-keys")


def test_set_without_equals_sign_is_refused(cli):
    refused(cli, *BASE, "--set", "num_envs", expect="--set expects key=value, got 'num_envs'")


# ------------------------------------------------------------------------------------ datasets


@pytest.fixture
def data_cache(tmp_path, monkeypatch):
    """(the pointmass expert dataset, the file where run.main looks for it in a private cache)."""
    from guitar_jax.data import collection, get_dataset, load_named_policy, settings

    good = get_dataset("pointmass_expert")  # from the real cache, before switching to the private one
    root = tmp_path / "cache"
    monkeypatch.setenv("GUITAR_JAX_CACHE", str(root))
    path = collection.cache_path(settings.SETTINGS["pointmass_expert"], gj.make_env("pointmass").fingerprint,
                                 load_named_policy("pointmass").sha256, root)
    path.parent.mkdir(parents=True)
    return good, path


def _write_arrays(path, ds, **edits):
    """The npz of `ds` with arrays replaced or (value None) dropped, bypassing validation."""
    arrays = {**ds.arrays(), "meta": np.array(ds.meta.to_json()), **edits}
    with open(path, "wb") as f:
        np.savez(f, **{k: v for k, v in arrays.items() if v is not None})


def test_missing_dataset_file_is_named(tmp_path, capsys):
    from guitar_jax.data.__main__ import main as data_main

    missing = tmp_path / "expert.npz"
    assert data_main(["info", str(missing)]) == 2
    assert capsys.readouterr().err == f"error: dataset file {missing} does not exist\n"


def test_truncated_dataset_file_is_named(cli, data_cache):
    good, path = data_cache
    blob = good.save(path).read_bytes()
    path.write_bytes(blob[: len(blob) // 2])
    refused(cli, *BASE, expect=f"dataset file {path} is truncated or corrupt")


def test_corrupt_dataset_file_is_named(cli, data_cache):
    good, path = data_cache
    blob = bytearray(good.save(path).read_bytes())
    mid = len(blob) // 3
    blob[mid:mid + 64] = bytes(b ^ 0xFF for b in blob[mid:mid + 64])  # inside an array: the zip CRC catches it
    path.write_bytes(bytes(blob))
    err = refused(cli, *BASE, expect=f"dataset file {path} is truncated or corrupt")
    assert "delete it and collect it again" in err


def test_dataset_with_a_missing_key_is_named(cli, data_cache):
    good, path = data_cache
    _write_arrays(path, good, reward=None)
    refused(cli, *BASE, expect=f"dataset file {path}: lacks the array(s) ['reward']")


def test_dataset_with_nans_is_named(cli, data_cache):
    good, path = data_cache
    obs = good.obs.copy()
    obs[3, 1] = np.nan
    _write_arrays(path, good, obs=obs)
    refused(cli, *BASE, expect=f"dataset file {path}: array 'obs' has 1 NaN/inf value(s), the first in row 3")


def test_dataset_of_another_model_is_refused(cli, data_cache):
    good, path = data_cache
    dataclasses.replace(good, meta=dataclasses.replace(good.meta, env="pointmass_heavy",
                                                      fingerprint="0123456789abcdef")).save(path)
    err = refused(cli, *BASE, expect="dataset recorded on env 'pointmass_heavy' (model 0123456789abcdef")
    assert f"does not match env 'pointmass' (model {gj.make_env('pointmass').fingerprint}" in err
    assert "differs in model fingerprint" in err


# ------------------------------------------------------------------------------------ checkpoints


def small_state(n=4):
    """A state shaped like a run's: arrays, a scalar, a PRNG key and a zero-size leaf."""
    return {"obs": jnp.arange(n * 3, dtype=jnp.float32).reshape(n, 3), "steps": jnp.int32(7),
            "key": jax.random.key(1), "act": jnp.zeros((n, 0))}


def test_corrupt_checkpoint_is_named(tmp_path):
    state = small_state()
    good = checkpoint.save(tmp_path / "checkpoints", 1, state)
    damages = {
        "emptied": lambda p: [f.unlink() for f in p.rglob("*") if f.is_file()],
        "metadata overwritten": lambda p: (p / "_METADATA").write_text("{"),
        "data truncated": lambda p: [f.write_bytes(f.read_bytes()[:8]) for f in p.rglob("d/*") if f.is_file()],
    }
    for step, (name, damage) in enumerate(damages.items(), start=2):
        broken = tmp_path / "checkpoints" / f"step_{step:09d}"
        broken.mkdir()
        for f in good.rglob("*"):
            target = broken / f.relative_to(good)
            target.mkdir(exist_ok=True) if f.is_dir() else target.write_bytes(f.read_bytes())
        damage(broken)
        with pytest.raises(checkpoint.CheckpointError) as err:
            checkpoint.restore(broken, state)
        msg = str(err.value)
        assert f"checkpoint {broken} cannot be restored into this run's state" in msg, (name, msg)
        assert "delete that folder to resume from the one before it" in msg
    np.testing.assert_array_equal(checkpoint.restore(good, state)["obs"], state["obs"])


TRUNCATED_RESTORE = """
import shutil
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp

from guitar_jax import checkpoint

state = {f"w{i:03d}": jnp.full((i % 7 + 1, 3), i, jnp.float32) for i in range(60)}
first = Path(sys.argv[1]) / "step_000000001"
with ocp.StandardCheckpointer() as ckptr:  # one array per leaf, the form before packing: 60 reads at once
    ckptr.save(first, {f"{i:05d}": np.asarray(x) for i, x in enumerate(jax.tree.leaves(state))})
for f in first.rglob("d/*"):
    f.write_bytes(f.read_bytes()[:8])
for step in range(1, 41):  # a fresh copy each time; one restore in 3 to 6 leaves reads behind
    path = first.with_name(f"step_{step:09d}")
    if step > 1:
        shutil.copytree(first, path)
    try:
        checkpoint.restore(path, state)
    except checkpoint.CheckpointError as err:
        message = str(err)
time.sleep(1)  # abandoned reads finish (and report) before the process exits


class Loud:  # any other unraisable exception is still reported
    def __del__(self):
        raise ValueError("still reported")


Loud()
print(f"error: {message}", file=sys.stderr)  # as run.main reports it
sys.exit(2)
"""


@pytest.mark.slow
def test_truncated_checkpoint_prints_only_the_error_line(tmp_path):
    """orbax abandons the other reads of a restore when one fails and closes its event loop; each
    abandoned read then printed a 'RuntimeError: Event loop is closed' traceback (10 to 50 of them
    after one restore in 3 to 6, of 60 arrays; some at exit). In a fresh process, as the user runs
    it: the one error line, and other unraisable exceptions are still shown."""
    proc = subprocess.run([sys.executable, "-c", TRUNCATED_RESTORE, str(tmp_path)], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "JAX_PLATFORMS": "cpu"})
    assert proc.returncode == 2, proc.stderr[-3000:]
    before, _, last = proc.stderr.rstrip("\n").rpartition("\n")
    assert last.startswith(f"error: checkpoint {tmp_path / 'step_000000040'} cannot be restored into this run's "
                           "state"), proc.stderr[-3000:]
    assert "Event loop is closed" not in before, before[-3000:]
    # Shown as "Exception ignored in: <function Loud.__del__ ..." or, seen once on a loaded machine
    # (2026-12-14), through asyncio's "Task exception was never retrieved" log: either way it is shown.
    assert "ValueError: still reported" in before and 'in __del__' in before, before[-3000:]


def test_checkpoint_of_another_config_is_refused(tmp_path):
    saved = checkpoint.save(tmp_path, 1, small_state(16))  # e.g. num_envs=16, resumed with num_envs=4
    with pytest.raises(checkpoint.CheckpointError) as err:
        checkpoint.restore(saved, small_state(4))
    msg = str(err.value)
    assert "holds another state than this run's (['obs'] is float32[16, 3] there, float32[4, 3] here)" in msg
    assert "written by a run of another config" in msg
    with pytest.raises(checkpoint.CheckpointError, match=r"\(3 stored arrays there, 4 here; "):
        checkpoint.restore(saved, {**small_state(16), "extra": jnp.ones(2)})
    with pytest.raises(checkpoint.CheckpointError, match=r"\['steps'\] is int32\[\] there, float32\[\] here"):
        checkpoint.restore(saved, {**small_state(16), "steps": jnp.float32(7)})


def test_resume_of_a_folder_that_is_no_run_is_refused(cli, tmp_path):
    rc, err, _ = cli("--resume", str(tmp_path / "nowhere"))
    assert rc == 2 and "no config.json there; is it a run folder of guitar_jax.run?" in err
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / "config.json").write_text('{"env": "pointmass", ')  # cut off
    rc, err, _ = cli("--resume", str(damaged))
    assert rc == 2 and "config.json is not valid JSON" in err, err
    (damaged / "config.json").write_text(json.dumps({"env": "pointmass", "num_envz": 3}))
    rc, err, _ = cli("--resume", str(damaged))
    assert rc == 2 and "unknown key 'num_envz'" in err, err
    assert sorted(p.name for p in damaged.iterdir()) == ["config.json"]  # a resumed folder is never removed


def test_resume_with_other_options_says_what_differs(cli, tmp_path):
    cfg = load_config("mm", "pointmass", "cpu")
    (tmp_path / "config.json").write_text(cfg.to_json())
    rc, err, _ = cli("--resume", str(tmp_path), "--set", "alpha=0.3", "--set", "num_envs=8")
    assert rc == 2 and "the run was made with another config (" in err
    assert "alpha: 0.0 -> 0.3" in err and f"num_envs: {cfg.num_envs} -> 8" in err


def test_resume_before_the_first_checkpoint_starts_over(cli, tmp_path, monkeypatch):
    """Killed after writing a metrics row but before its first checkpoint: the row is dropped, since
    the resumed run computes it again (it would be written twice otherwise)."""
    cfg = load_config("mm", "pointmass", "cpu")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "config.json").write_text(cfg.to_json())
    (run_dir / "metrics.jsonl").write_text('{"train/env_steps": 20480}\n')
    (run_dir / "checkpoints" / "step_000000001.orbax-checkpoint-tmp").mkdir(parents=True)
    seen = {}

    def fake_train(c, d, **kw):
        seen["metrics"] = (d / "metrics.jsonl").exists()
        return {"finished": True}

    monkeypatch.setattr(run_lib, "train", fake_train)
    rc, err, _ = cli("--resume", str(run_dir))
    assert rc == 0, err
    assert seen == {"metrics": False}


# ------------------------------------------------------------------------------------ writing


def test_unwritable_out_folder_is_named(cli, tmp_path, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    if os.access(locked, os.W_OK):  # root ignores permission bits: refuse as the kernel does for a user
        real = Path.mkdir

        def mkdir(self, *args, **kwargs):
            if self != locked and self.is_relative_to(locked):
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
            return real(self, *args, **kwargs)

        monkeypatch.setattr(Path, "mkdir", mkdir)
    try:
        rc, err, _ = cli(*BASE, out=locked / "runs")
    finally:
        locked.chmod(0o755)
    assert rc == 2 and err.startswith(f"error: --out {locked / 'runs'}: cannot create the run folder "), err
    assert "(Permission denied); choose a writable folder with --out" in err
    assert not (locked / "runs").exists()
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    rc, err, _ = cli(*BASE, out=a_file / "runs")
    assert rc == 2 and "cannot create the run folder" in err and "(Not a directory)" in err, err


def test_disk_full_at_run_start_leaves_no_folder(cli, monkeypatch):
    real = Path.write_text

    def write_text(self, *args, **kwargs):
        if self.name == "config.json":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", write_text)
    err = refused(cli, *BASE, expect="[Errno 28] No space left on device")
    assert "(the disk is full; run folder" in err and "then start the run again" in err


def test_disk_full_during_a_checkpoint_save_keeps_the_last_one(tmp_path, monkeypatch):
    """orbax's last write of a save (its commit marker) fails with ENOSPC: the half-written
    temporary folder is removed and the checkpoint before it still restores."""
    from orbax.checkpoint._src.path import async_path

    state = small_state()
    first = checkpoint.save(tmp_path / "checkpoints", 1, state)
    real = async_path.write_text

    async def full_disk(path, text):
        if "commit_success" in str(path):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return await real(path, text)

    monkeypatch.setattr(async_path, "write_text", full_disk)
    with pytest.raises(checkpoint.CheckpointError) as err:
        checkpoint.save(tmp_path / "checkpoints", 2, state)
    msg = str(err.value)
    assert "cannot write checkpoint" in msg and "step_000000002" in msg and "No space left on device" in msg
    assert f"Last complete checkpoint: {first}" in msg and "--resume RUN_DIR" in msg
    assert sorted(p.name for p in (tmp_path / "checkpoints").iterdir()) == ["step_000000001"]
    np.testing.assert_array_equal(checkpoint.restore(first, state)["obs"], state["obs"])


def test_disk_full_during_training_says_how_to_resume(cli, monkeypatch):
    """A write of train() fails (here: metrics.jsonl after the first checkpoint): the folder is
    kept and the message names --resume."""
    def fake_train(cfg, run_dir, **kw):
        checkpoint.save(run_dir / "checkpoints", 1, small_state())
        (run_dir / "metrics.jsonl").write_text("{}\n")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(run_dir / "metrics.jsonl"))

    monkeypatch.setattr(run_lib, "train", fake_train)
    rc, err, out = cli(*BASE)
    (run_dir,) = out.iterdir()
    assert rc == 2 and "No space left on device" in err and "the disk is full" in err
    assert f"then resume with --resume {run_dir}" in err
    assert (run_dir / "checkpoints" / "step_000000001").is_dir()
