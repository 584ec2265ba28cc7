"""Datasets: the `.npz` format and its validation, tremble collection, the paper's settings.

    from guitar_jax.data import Dataset, collect, get_dataset
    ds = get_dataset("ant_long_legs_offline")     # generated once from the shipped policy, cached
    ds.check_env(env)                             # refuses data of another model
    qpos, qvel, t = ds.states()[:3]               # for a ResetBuffer

A setting's data flows one way: settings (a name -> its recipe) -> collection (the cache, or acting
in the env) -> format (the Dataset: held, saved, loaded, validated).
"""

from guitar_jax.data.collection import collect, load_named_policy, shipped_policies
from guitar_jax.data.format import Dataset, DatasetError, DatasetMeta, EnvMismatchError
from guitar_jax.data.settings import SETTINGS, DatasetSetting, get_dataset, get_datasets

__all__ = [
    "Dataset",
    "DatasetError",
    "DatasetMeta",
    "DatasetSetting",
    "EnvMismatchError",
    "SETTINGS",
    "collect",
    "get_dataset",
    "get_datasets",
    "load_named_policy",
    "shipped_policies",
]
