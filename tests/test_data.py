"""Dataset format, validation, atomic save, model checks, and tremble collection on pointmass."""

import dataclasses
import json
import types
import zipfile

import numpy as np
import pytest

from guitar_jax.data import format as fmt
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
    synthetic(seed=1).save(target)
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
    assert_same(Dataset.load(target), synthetic(seed=1))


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


def _rewrite(tmp_path, name, edit) -> "Path":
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
