"""Loading a Config: TOML layers, `--set` overrides, and their checks.

    cfg = load_config("guitar", env="ant_long_legs", preset="cpu", overrides={"sac.batch_size": 512})

Layers, later ones winning: configs/base.toml, configs/presets/<preset>.toml, the env's table
in configs/envs.toml, configs/algos/<algo>.toml, then `overrides` (dotted keys, as `--set`).
"""

import dataclasses
import json
import tomllib
from typing import Any

from guitar_jax.config.schema import ALGOS, Config, ConfigError, one_of
from guitar_jax.paths import data_dir, env_names


def valid_keys(obj=None, prefix: str = "") -> list[str]:
    """Every dotted key `--set` accepts."""
    obj = Config() if obj is None else obj
    keys = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        keys += valid_keys(v, f"{prefix}{f.name}.") if dataclasses.is_dataclass(v) else [prefix + f.name]
    return keys


def key_help(obj=None, prefix: str = "") -> dict[str, str]:
    """{dotted key: help line} of every key `--set` accepts, from the fields' metadata."""
    obj = Config() if obj is None else obj
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out.update(key_help(v, f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = f.metadata.get("help", "")
    return out


def _coerce(key: str, template: Any, value: Any, hint: Any) -> Any:
    """value (from TOML or a `--set` string) as the type of the field it replaces."""
    name_or_list = "tuple" in str(hint) and "str" in str(hint)  # e.g. disc.features, whatever its current value
    if isinstance(value, str) and name_or_list and value.strip().startswith("["):
        # A field that is a name or a list (disc.features: "full" or obs indices such as [0]).
        try:
            value = json.loads(value.strip())
        except json.JSONDecodeError:
            raise ConfigError(f"{key} must be a name or a JSON list such as [0, 1], got {value!r}") from None
    if isinstance(value, str) and not isinstance(template, str):
        text = value.strip()
        try:
            value = json.loads(text)
        except json.JSONDecodeError:
            if text.lower() in ("none", "null"):
                value = None
            elif "," in text:
                value = [json.loads(x) if x.strip().lstrip("-").replace(".", "", 1).isdigit() else x.strip()
                         for x in text.split(",")]
            else:
                value = text  # e.g. features=state
    if value is None:
        return None
    if isinstance(template, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{key} must be true or false, got {value!r}")
        return value
    if isinstance(template, int) and not isinstance(template, bool):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int) or isinstance(value, bool):
            raise ConfigError(f"{key} must be an integer, got {value!r}")
        return value
    if isinstance(template, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{key} must be a number, got {value!r}")
        return float(value)
    if isinstance(template, tuple) and isinstance(value, (int, float)) and not isinstance(value, bool):
        # e.g. disc.hidden=64: one layer of 64, or as many 64s as the default has layers? Ask for the list.
        if key.rpartition(".")[2].endswith("hidden"):
            if not isinstance(value, int):
                raise ConfigError(f"{key} is a list of hidden-layer widths (positive integers), got {value}")
            raise ConfigError(f"{key} is a list of hidden-layer widths, got the single number {value}; write "
                              f"{key}=[{value},{value}] for two hidden layers of {value}, or {key}=[{value}] for one")
        raise ConfigError(f"{key} is a list, got the single number {value}; write {key}=[{value}] for a list of one")
    if isinstance(value, list):
        ints = isinstance(template, tuple) and template and all(isinstance(x, int) for x in template)
        if ints or "tuple[int" in str(hint):
            bad = [x for x in value if isinstance(x, bool) or not isinstance(x, (int, float))
                   or (isinstance(x, float) and not x.is_integer())]
            if bad:  # an empty list passes: no hidden layers is a valid (linear) net
                raise ConfigError(f"{key} must be a list of integers, got {value!r}")
            value = [int(x) for x in value]
            if key.rpartition(".")[2].endswith("hidden") and any(x <= 0 for x in value):
                raise ConfigError(f"{key} widths must be positive integers, got {value!r}")
        return tuple(value)
    return value


def apply_overrides(cfg, overrides: dict[str, Any], source: str = "--set", prefix: str = ""):
    """A copy of cfg with dotted-key overrides applied; unknown keys list the valid ones.

    `prefix` is the dotted path of `cfg` inside the run's Config ("disc." for its discriminator
    section), so that every message names the key as `--set` spells it."""
    nested: dict[str, dict] = {}
    changes = {}
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    for key, value in overrides.items():
        head, _, rest = key.partition(".")
        if head not in fields:
            raise ConfigError(f"{source}: unknown key '{prefix}{key}'; valid keys: {', '.join(valid_keys())}")
        current = getattr(cfg, head)
        if rest:
            if not dataclasses.is_dataclass(current):
                raise ConfigError(f"{source}: '{prefix}{head}' has no sub-keys (got '{prefix}{key}')")
            nested.setdefault(head, {})[rest] = value
        elif dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ConfigError(f"{source}: '{prefix}{key}' is a section; set its keys, e.g. "
                                  f"{prefix}{key}.{dataclasses.fields(current)[0].name}=...")
            nested.setdefault(head, {}).update(value)
        else:
            changes[head] = _coerce(prefix + key, current, value, fields[head].type)
    for head, sub in nested.items():
        changes[head] = apply_overrides(getattr(cfg, head), sub, source, prefix=f"{prefix}{head}.")
    try:
        return dataclasses.replace(cfg, **changes)
    except ValueError as err:  # a section's own validation (its __post_init__), naming its field
        raise ConfigError(f"{source}: {prefix}{err}") from None


def _flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    out = {}
    for k, v in table.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def _read(path) -> dict:
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from err


def check_env(env: str) -> None:
    """Raises ConfigError unless `env` is a registered variant (a spec under envs/)."""
    if env not in env_names():
        raise ConfigError(f"env '{env}' is unknown; valid envs: {', '.join(env_names())}")


def presets() -> list[str]:
    return sorted(p.stem for p in (data_dir("configs") / "presets").glob("*.toml"))


def irl_settings(envs_table: dict | None = None) -> list[str]:
    """The learner envs of configs/envs.toml that name expert data: the IRL settings."""
    table = _read(data_dir("configs") / "envs.toml") if envs_table is None else envs_table
    return sorted(name for name, entry in table.items() if entry.get("expert_data"))


def load_config(algo: str = "guitar", env: str = "humanoid_long_thigh", preset: str = "cpu",
                overrides: dict[str, Any] | None = None) -> Config:
    """The validated config of one run (see the module docstring for the layers)."""
    root = data_dir("configs")
    one_of("algo", algo, ALGOS)
    if preset not in presets():
        raise ConfigError(f"preset '{preset}' is unknown; valid presets: {', '.join(presets())}")
    cfg = Config(env=env, algo=algo, preset=preset)
    layers = [(root / "base.toml", _read(root / "base.toml")),
              (root / "presets" / f"{preset}.toml", _read(root / "presets" / f"{preset}.toml"))]
    envs_table = _read(root / "envs.toml")
    check_env(env)
    env_layer = dict(envs_table.get(env, {}))
    by_preset = env_layer.pop("preset", {}).get(preset, {})
    layers += [(root / "envs.toml", env_layer), (root / "envs.toml", by_preset),
               (root / "algos" / f"{algo}.toml", _read(root / "algos" / f"{algo}.toml"))]
    # An algorithm may pick its reset per env (e.g. GUITAR: offline states or the expert+offline mix).
    algo_env = envs_table.get(env, {}).get("algo", {}).get(algo, {})
    layers.append((root / "envs.toml", algo_env))
    for path, table in layers:
        table = {k: v for k, v in table.items() if k != "algo"}
        cfg = apply_overrides(cfg, _flatten(table), source=str(path))
    if overrides:
        cfg = apply_overrides(cfg, overrides)
    if cfg.algo != "bc" and not cfg.expert_data:
        settings = irl_settings(envs_table)
        trains = sorted(name for name, table in envs_table.items()
                        if env in (table.get("expert_policy"), table.get("realizable_policy")))
        role = f" (it is the env the policies of setting {', '.join(trains)} are trained on)" if trains else ""
        raise ConfigError(
            f"env '{env}' has no IRL setting in configs/envs.toml (no expert_data){role}; the settings are: "
            f"{', '.join(settings)}. To run on '{env}' anyway, name the data: --set expert_data=NAME "
            f"--set offline_data=NAME (python -m guitar_jax.data settings lists them)")
    return cfg.validate()


# Keys of switches that were removed, with the behaviour that remains.
REMOVED_KEYS = {"ppo.normalize_first": True, "ppo.gae_per_minibatch": True, "ppo.advantage": "brax",
                "disc.optimizer": "oadam", "disc.adam_eps": 1e-8, "sac.scan_unroll": None}


def saved_value(saved: dict, key: str):
    for part in key.split("."):
        saved = saved[part]
    return saved


def config_from_dict(saved: dict, source: str = "config.json") -> Config:
    """The Config written by `Config.to_json` (a run folder's config.json), validated."""
    flat = _flatten(saved)
    # Runs saved before the key existed (2026-12-18) ended their learners' episodes on terminations.
    flat.setdefault("learner_terminations", True)
    for key, kept in REMOVED_KEYS.items():  # switches since removed: fine where they held the kept value
        if key in flat and flat.pop(key) != kept:
            raise ConfigError(f"{source}: the run used {key}={saved_value(saved, key)!r}, a switch that no longer "
                              f"exists (the code keeps {key}={kept!r}); start a new run")
    cfg = apply_overrides(Config(), flat, source=source)
    check_env(cfg.env)
    return cfg.validate()


def parse_sets(items: list[str]) -> dict[str, str]:
    """`["a.b=1", "c=x"]` -> `{"a.b": "1", "c": "x"}`."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set expects key=value, got '{item}'; valid keys: {', '.join(valid_keys())}")
        out[key.strip()] = value
    return out


def diff(a: Config, b: Config) -> dict[str, tuple]:
    """Dotted keys whose values differ between two configs."""
    fa, fb = _flatten(a.to_dict()), _flatten(b.to_dict())
    return {k: (fa.get(k), fb.get(k)) for k in sorted(set(fa) | set(fb)) if fa.get(k) != fb.get(k)}
