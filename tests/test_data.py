"""Dataset format, validation, atomic save, model checks, and tremble collection on pointmass."""

import dataclasses
import json
import types
from pathlib import Path

import numpy as np
import pytest

from guitar_jax.data.format import Dataset, DatasetError, DatasetMeta, EnvMismatchError


def synthetic(n=37, obs=5, act=2, nq=3, nv=3, goal=0, seed=0, fingerprint="abc123") -> Dataset:
    """A valid dataset of random numbers in three episodes (format tests need no env)."""
    rng = np.random.default_rng(seed)
    lengths = [n // 3, n // 3, n - 2 * (n // 3)]
    episode_id = np.concatenate([np.full(k, i) for i, k in enumerate(lengths)])
    t = np.concatenate([np.arange(k) for k in lengths])
    done = np.zeros(n, np.float32)
    done[np.cumsum(lengths) - 1] = 1.0
    truncation = done.copy()
    truncation[lengths[0] - 1] = 0.0  # the first episode terminated
    meta = DatasetMeta(env="toy", fingerprint=fingerprint, nq=nq, nv=nv, obs_size=obs, action_size=act,
                       goal_size=goal, policy="random", tremble=0.3, seed=seed, n=n, extra={"max_t": None})
    return Dataset(
        obs=rng.normal(size=(n, obs)), action=rng.uniform(-1, 1, (n, act)), next_obs=rng.normal(size=(n, obs)),
        qpos=rng.normal(size=(n, nq)), qvel=rng.normal(size=(n, nv)), t=t, episode_id=episode_id,
        reward=rng.normal(size=n), done=done, truncation=truncation, trembled=rng.uniform(size=n) < 0.3,
        meta=meta, goal=rng.normal(size=(n, goal)) if goal else None,
    )


def assert_same(a: Dataset, b: Dataset):
    assert a.meta == b.meta
    assert set(a.arrays()) == set(b.arrays())
    for name, value in a.arrays().items():
        other = b.arrays()[name]
        assert value.dtype == other.dtype and value.shape == other.shape, name
        np.testing.assert_array_equal(value, other, err_msg=name)


# --------------------------------------------------------------------------------- format


@pytest.mark.parametrize("goal", [0, 2])
def test_round_trip_is_exact(tmp_path, goal):
    ds = synthetic(goal=goal)
    path = ds.save(tmp_path / "d.npz")
    back = Dataset.load(path)
    assert_same(ds, back)
    assert back.meta.version and back.meta.created
    assert (back.goal is None) == (goal == 0)
    assert list(tmp_path.iterdir()) == [path]  # no temp file left behind
    # a path without the .npz suffix is written as given
    assert_same(ds, Dataset.load(ds.save(tmp_path / "plain")))


def test_saved_file_has_a_plain_files_mode(tmp_path):
    # The temp file behind the atomic write is 0600; the dataset gets the mode open() would give it.
    path = synthetic().save(tmp_path / "d.npz")
    plain = tmp_path / "plain.bin"
    plain.write_bytes(b"")
    assert path.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777


def test_file_is_plain_npz_without_pickle(tmp_path):
    path = synthetic().save(tmp_path / "d.npz")
    with np.load(path, allow_pickle=False) as npz:
        meta = json.loads(str(npz["meta"][()]))
        assert meta["env"] == "toy" and meta["fingerprint"] == "abc123" and meta["nq"] == 3
        for key in ("obs", "action", "next_obs", "qpos", "qvel", "t", "episode_id", "reward", "done",
                    "truncation", "trembled"):
            assert key in npz.files
        assert npz["t"].dtype == np.int32 and npz["episode_id"].dtype == np.int32 and npz["trembled"].dtype == bool


def test_views():
    ds = synthetic(goal=2)
    tr = ds.transitions()
    np.testing.assert_array_equal(np.asarray(tr.obs), ds.obs)
    np.testing.assert_array_equal(np.asarray(tr.next_obs), ds.next_obs)
    # discount is 0 only on the terminated (not truncated) end
    np.testing.assert_array_equal(np.asarray(tr.discount), 1.0 - ds.done * (1.0 - ds.truncation))
    assert float(np.asarray(tr.discount).min()) == 0.0 and int((np.asarray(tr.discount) == 0).sum()) == 1
    qpos, qvel, t, goal = ds.states()
    assert qpos.shape == (len(ds), 3) and qvel.shape == (len(ds), 3) and t.shape == (len(ds),)
    assert goal.shape == (len(ds), 2)
    assert len(synthetic().states()) == 3
    head = ds.take(5)
    assert len(head) == 5 and head.meta.n == 5
    np.testing.assert_array_equal(head.obs, ds.obs[:5])
    with pytest.raises(ValueError, match="take"):
        ds.take(len(ds) + 1)


def test_save_failure_leaves_target_untouched(tmp_path, monkeypatch):
    target = tmp_path / "d.npz"
    original = synthetic(seed=1)  # kept: a second synthetic(seed=1) has another `created` stamp
    original.save(target)
    before = target.read_bytes()
    calls = {"n": 0}
    real = np.lib.format.write_array

    def fail_midway(*args, **kwargs):  # write a few arrays, then die as a full disk would
        calls["n"] += 1
        if calls["n"] > 3:
            raise OSError("simulated failure during save")
        return real(*args, **kwargs)

    monkeypatch.setattr(np.lib.format, "write_array", fail_midway)
    with pytest.raises(OSError, match="simulated"):
        synthetic(seed=2).save(target)
    assert calls["n"] > 3  # the failure did happen part-way through the write
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.npz"]
    monkeypatch.undo()
    assert_same(Dataset.load(target), original)


# --------------------------------------------------------------------------------- validation


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.npz"):
        Dataset.load(tmp_path / "nope.npz")


def test_truncated_and_corrupt_files(tmp_path):
    good = synthetic().save(tmp_path / "good.npz").read_bytes()
    cases = {
        "truncated.npz": good[: len(good) // 2],
        "empty.npz": b"",
        "garbage.npz": b"this is not a zip file at all" * 10,
    }
    # flip bytes inside the first array's data: the zip CRC check must catch it
    corrupt = bytearray(good)
    mid = len(good) // 3
    corrupt[mid:mid + 16] = bytes(b ^ 0xFF for b in corrupt[mid:mid + 16])
    cases["corrupt.npz"] = bytes(corrupt)
    for name, blob in cases.items():
        path = tmp_path / name
        path.write_bytes(blob)
        with pytest.raises(DatasetError) as err:
            Dataset.load(path)
        assert name in str(err.value), err.value


def _rewrite(tmp_path, name, edit) -> Path:
    """Saves a synthetic dataset with its arrays edited by `edit(dict)` (bypassing validation)."""
    ds = synthetic()
    arrays = {**ds.arrays(), "meta": np.array(ds.meta.to_json())}
    edit(arrays)
    path = tmp_path / name
    with open(path, "wb") as f:
        np.savez(f, **arrays)
    return path


@pytest.mark.parametrize(
    "edit, problem",
    [
        (lambda a: a.pop("reward"), "reward"),
        (lambda a: a.pop("meta"), "meta"),
        (lambda a: a.update(qvel=a["qvel"][:-1]), "inconsistent lengths"),
        (lambda a: a.update(obs=a["obs"][:, :-1]), "obs"),
        (lambda a: a["next_obs"].__setitem__((4, 1), np.nan), "NaN"),
        (lambda a: a["reward"].__setitem__(7, np.inf), "NaN/inf"),
        (lambda a: a.update(meta=np.array("{not json")), "meta"),
        (lambda a: a.update(meta=np.array(json.dumps({"env": "toy"}))), "lacks"),
        (lambda a: a["done"].__setitem__(0, 0.5), "done"),
    ],
    ids=["missing-key", "missing-meta", "lengths", "width", "nan", "inf", "bad-json", "meta-keys", "flags"],
)
def test_bad_contents_name_file_and_problem(tmp_path, edit, problem):
    path = _rewrite(tmp_path, "bad.npz", edit)
    with pytest.raises(DatasetError) as err:
        Dataset.load(path)
    assert str(path) in str(err.value) and problem in str(err.value), err.value


def test_dataset_error_is_value_error():
    assert issubclass(DatasetError, ValueError) and issubclass(EnvMismatchError, ValueError)
    with pytest.raises(DatasetError, match="metadata says n"):
        dataclasses.replace(synthetic(), meta=dataclasses.replace(synthetic().meta, n=3))


# --------------------------------------------------------------------------------- model checks


def _fake_env(**over):
    base = dict(name="toy", fingerprint="abc123", nq=3, nv=3, observation_size=5, action_size=2)
    return types.SimpleNamespace(**{**base, **over})


def test_check_env_refuses_other_models():
    ds = synthetic()
    ds.check_env(_fake_env())
    with pytest.raises(EnvMismatchError) as err:
        ds.check_env(_fake_env(name="toy_long", fingerprint="ffff"))
    msg = str(err.value)
    assert "toy" in msg and "abc123" in msg and "toy_long" in msg and "ffff" in msg and "fingerprint" in msg
    with pytest.raises(ValueError, match="nq 3 vs 4"):
        ds.check_env(_fake_env(nq=4))
    with pytest.raises(ValueError, match="nv 3 vs 2"):
        ds.check_env(_fake_env(nv=2))
    # same_model=False: another model of the same sizes (a misspecified expert) is accepted
    ds.check_env(_fake_env(fingerprint="ffff"), same_model=False)
    with pytest.raises(ValueError, match="observation size"):
        ds.check_env(_fake_env(fingerprint="ffff", observation_size=6), same_model=False)


# --------------------------------------------------------------------------------- collection
# One small policy on pointmass; every collect below with (8 envs, 100-step chunks, this network)
# reuses one compiled chunk function.

N_ENVS, N = 8, 1500


@pytest.fixture(scope="module")
def pm():
    import jax

    import guitar_jax as gj
    from guitar_jax.policy import PolicyNetwork
    from guitar_jax.data import collect

    env = gj.make_env("pointmass")
    network = PolicyNetwork(env.observation_size, env.action_size, hidden=(16, 16))
    params = network.init(jax.random.key(3))
    ds = collect(env, (network, params), N, tremble=0.3, seed=0, num_envs=N_ENVS, policy_name="tiny")
    return types.SimpleNamespace(env=env, network=network, params=params, ds=ds)


@pytest.mark.slow
def test_collected_dataset_is_whole_episodes(pm):
    ds, env = pm.ds, pm.env
    assert N <= len(ds) < N + N_ENVS * env.episode_length
    assert ds.meta.env == "pointmass" and ds.meta.fingerprint == env.fingerprint and ds.meta.n == len(ds)
    assert ds.meta.policy == "tiny" and ds.meta.tremble == 0.3 and ds.meta.extra["n_requested"] == N
    assert ds.goal is not None and ds.goal.shape == (len(ds), env.goal_size)
    ids = ds.episode_id
    assert ids[0] == 0 and np.all(np.diff(ids) >= 0) and np.all(np.diff(ids) <= 1)  # contiguous, unique
    for e in np.unique(ids):
        rows = np.nonzero(ids == e)[0]
        np.testing.assert_array_equal(ds.t[rows], np.arange(rows.size))  # from the start distribution
        assert ds.done[rows[-1]] == 1.0 and not ds.done[rows[:-1]].any()  # recorded whole
        # within an episode the next row starts where this one ended
        np.testing.assert_allclose(ds.obs[rows[1:]], ds.next_obs[rows[:-1]], rtol=0, atol=0)
        assert np.all(ds.goal[rows] == ds.goal[rows[0]])
    ds.check_env(env)


@pytest.mark.slow
def test_recorded_action_is_the_executed_one(pm):
    ds = pm.ds
    mode = np.asarray(pm.network.mode(pm.params, ds.obs))
    own = ~ds.trembled
    np.testing.assert_allclose(ds.action[own], mode[own], atol=1e-5)  # deterministic mode
    assert np.all(np.abs(ds.action[ds.trembled] - mode[ds.trembled]).max(axis=-1) > 1e-3)
    assert np.all(np.abs(ds.action) <= 1.0)


@pytest.mark.slow
def test_tremble_fraction_matches_p(pm):
    n, p = len(pm.ds), pm.ds.meta.tremble
    sigma = np.sqrt(p * (1 - p) / n)
    assert abs(pm.ds.trembled.mean() - p) < 4 * sigma, (pm.ds.trembled.mean(), p, sigma)


@pytest.mark.slow
def test_states_restore_the_recorded_observations(pm):
    import jax

    ds, env = pm.ds, pm.env
    rows = np.arange(0, len(ds), 97)
    qpos, qvel, t, goal = (np.asarray(x)[rows] for x in ds.states())
    keys = jax.random.split(jax.random.key(0), rows.size)
    states = jax.jit(jax.vmap(env.reset_to))(qpos, qvel, t, keys, goal)
    np.testing.assert_allclose(np.asarray(states.obs), ds.obs[rows], atol=1e-5)
    np.testing.assert_array_equal(np.asarray(states.info["t"]), ds.t[rows])


@pytest.mark.slow
def test_collection_is_deterministic_for_a_seed(pm):
    from guitar_jax.data import collect

    again = collect(pm.env, (pm.network, pm.params), N, tremble=0.3, seed=0, num_envs=N_ENVS, policy_name="tiny")
    for name, value in pm.ds.arrays().items():
        np.testing.assert_array_equal(value, again.arrays()[name], err_msg=name)
    other = collect(pm.env, (pm.network, pm.params), N, tremble=0.3, seed=1, num_envs=N_ENVS)
    assert other.obs.shape[1:] == pm.ds.obs.shape[1:]
    m = min(len(other), len(pm.ds))
    assert not np.array_equal(other.obs[:m], pm.ds.obs[:m])


@pytest.mark.slow
def test_random_policy_and_cut_at_max_t(pm):
    from guitar_jax.data import collect

    ds = collect(pm.env, "random", 200, tremble=0.0, seed=2, num_envs=N_ENVS, max_t=30, chunk_steps=100)
    assert ds.meta.policy == "random" and ds.meta.extra["max_t"] == 30
    assert ds.t.max() == 29 and len(ds) >= 200
    ends = np.nonzero(ds.done)[0]
    assert ends.size == ds.num_episodes
    # pointmass never terminates, so every episode is cut at T=30 and marked as a time limit
    np.testing.assert_array_equal(ds.t[ends], 29)
    np.testing.assert_array_equal(ds.truncation[ends], 1.0)
    assert not ds.trembled.any()
    # uniform actions: mean near 0, spread near 1/sqrt(3)
    assert abs(ds.action.mean()) < 0.1 and abs(ds.action.std() - 3 ** -0.5) < 0.05


@pytest.mark.slow
def test_collected_dataset_refused_for_another_model(pm, tmp_path):
    ds, env = pm.ds, pm.env
    other = types.SimpleNamespace(name="pointmass_heavy", fingerprint="0" * 16, nq=env.nq, nv=env.nv,
                                  observation_size=env.observation_size, action_size=env.action_size)
    with pytest.raises(ValueError, match="pointmass_heavy") as err:
        ds.check_env(other)
    assert env.fingerprint in str(err.value)
    # a file whose metadata fingerprint was edited is refused for the real env
    edited = dataclasses.replace(ds, meta=dataclasses.replace(ds.meta, fingerprint="deadbeefdeadbeef"))
    back = Dataset.load(edited.save(tmp_path / "edited.npz"))
    with pytest.raises(EnvMismatchError, match="deadbeefdeadbeef"):
        back.check_env(env)


@pytest.mark.slow
def test_policy_names_and_settings(pm, tmp_path, monkeypatch):
    from guitar_jax.policy import save_policy
    from guitar_jax.data import collection as collect_mod
    from guitar_jax.data import settings

    with pytest.raises(FileNotFoundError, match="Shipped experts") as err:
        collect_mod.load_named_policy("no_such_expert")
    assert "random" in str(err.value) and "save_policy" in str(err.value)
    with monkeypatch.context() as m:  # a recipe whose policy is not shipped: the command to train it
        m.setattr(collect_mod, "EXPERTS_DIR", tmp_path / "no_params")
        with pytest.raises(FileNotFoundError, match=r"none yet.*python -m guitar_jax\.experts\.train humanoid`"):
            collect_mod.load_named_policy("humanoid")
    with pytest.raises(ValueError, match="ant_finite_offline"):
        settings.get_dataset("no_such_setting")
    s = settings.SETTINGS["humanoid_finite_offline"]
    assert s.tremble == 0.05 and s.n == 25_000 and settings.SETTINGS["ant_finite_expert"].take == 50
    assert settings.settings_for("antmaze_time")["offline"].max_t == 50
    # the maze settings sample the policy's actions; the others act with its mode
    assert {s.name for s in settings.SETTINGS.values() if not s.deterministic} == {
        "antmaze_block_expert", "antmaze_block_offline", "antmaze_time_expert", "antmaze_time_offline"}

    # a setting generated on first use, then served from the cache
    path = tmp_path / "tiny.msgpack"
    save_policy(path, pm.network, pm.params, {"trained_on": "nothing"})
    tiny = settings.DatasetSetting("tiny_offline", "pointmass", "offline", "pointmass", str(path), n=800,
                                   tremble=0.2, seed=5, num_envs=N_ENVS, deterministic=False)
    monkeypatch.setitem(settings.SETTINGS, "tiny_offline", tiny)
    first = settings.get_dataset("tiny_offline", cache_root=tmp_path)
    cached = list((tmp_path / "datasets").glob("tiny_offline-*.npz"))
    assert len(cached) == 1 and first.meta.extra["setting"] == "tiny_offline"
    assert first.meta.extra["policy_meta"] == {"trained_on": "nothing"}
    assert first.meta.extra["deterministic"] is False  # the setting's action mode reaches the collection

    def no_collect(*a, **k):
        raise AssertionError("collected again instead of loading the cache")

    monkeypatch.setattr(collect_mod, "collect", no_collect)
    second = settings.get_dataset("tiny_offline", cache_root=tmp_path)
    assert_same(first, second)


def test_cache_keys_are_those_of_datasets_cached_before():
    """A setting's cache file name depends only on its content: files cached by earlier versions are found.
    The digests were computed with the code of 1cca99b for a fixed fingerprint and policy hash."""
    from guitar_jax.data import collection, settings

    fingerprint, sha = "0123456789abcdef", "f" * 64
    for name, digest in (("pointmass_expert", "c985bbcecc6ea5bf"), ("antmaze_time_offline", "9d69928416dcca19")):
        path = collection.cache_path(settings.SETTINGS[name], fingerprint, sha, Path("/r"))
        assert path == Path(f"/r/datasets/{name}-{digest}.npz")


@pytest.mark.slow
def test_cli_collect_and_info(pm, tmp_path, capsys):
    from guitar_jax.policy import save_policy
    from guitar_jax.data.__main__ import main

    policy = tmp_path / "p.msgpack"
    save_policy(policy, pm.network, pm.params)
    out = tmp_path / "cli.npz"
    assert main(["collect", "--policy", str(policy), "--env", "pointmass", "--n", "800", "--tremble", "0.1",
                 "--out", str(out), "--seed", "4", "--num-envs", str(N_ENVS)]) == 0
    ds = Dataset.load(out)
    assert ds.meta.seed == 4 and ds.meta.tremble == 0.1 and len(ds) >= 800
    capsys.readouterr()
    assert main(["info", str(out)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["meta"]["fingerprint"] == pm.env.fingerprint and info["summary"]["n"] == len(ds)
    assert main(["info", str(tmp_path / "missing.npz")]) == 2
    assert "missing.npz" in capsys.readouterr().err
    assert main(["collect", "--policy", "no_such_expert", "--env", "pointmass", "--n", "10", "--out",
                 str(tmp_path / "x.npz")]) == 2
    assert "Shipped experts" in capsys.readouterr().err


def test_hopper_finite_setting_matches_the_paper_and_names_its_training_command(tmp_path, monkeypatch):
    """Appendix E: 600 expert pairs, offline tremble 0.05; BC roll-in resets (appendix F). With no
    hopper policy shipped, the data stops with the error that names the recipe's command."""
    from guitar_jax.config import load_config
    from guitar_jax.data import collection as collect_mod
    from guitar_jax.data import settings

    found = settings.settings_for("hopper")
    expert, offline = found["expert"], found["offline"]
    assert (expert.n, expert.take, expert.tremble, expert.policy, expert.env) == (600, 600, 0.0, "hopper", "hopper")
    assert (offline.tremble, offline.policy, offline.deterministic) == (0.05, "hopper", True)
    cfg = load_config("guitar", "hopper", "cpu")
    assert (cfg.expert_data, cfg.offline_data) == ("hopper_finite_expert", "hopper_finite_offline")
    assert (cfg.expert_policy, cfg.realizable_policy, cfg.reset_mode, cfg.reset) == ("hopper", "hopper", "bc_rollin", "mix")
    monkeypatch.setattr(collect_mod, "EXPERTS_DIR", tmp_path / "no_params")
    with pytest.raises(FileNotFoundError, match=r"policy 'hopper' not found.*python -m guitar_jax\.experts\.train hopper`"):
        settings.get_dataset("hopper_finite_expert", cache_root=tmp_path)
