"""One frozen, validated config per run: variant spec + algorithm + preset + overrides.

    cfg = load_config("guitar", env="ant_long_legs", preset="cpu", overrides={"sac.batch_size": 512})

Layers, later ones winning: configs/base.toml, configs/presets/<preset>.toml, the env's table
in configs/envs.toml, configs/algos/<algo>.toml, then `overrides` (dotted keys, as `--set`).
"""

import dataclasses
import json
import tomllib
from typing import Any

from guitar_jax.agents.bc import BCConfig
from guitar_jax.agents.ppo import PPOConfig
from guitar_jax.agents.sac import SACConfig
from guitar_jax.envs.wrapper import TrainEnv, backend_auto_reset
from guitar_jax.irl.discriminator import DiscriminatorConfig
from guitar_jax.paths import data_dir

ALGOS = ("guitar", "filter", "mm", "bc", "bc_mix")
RESETS = ("start", "expert", "offline", "mix")


class ConfigError(ValueError):
    """A config value, key, preset or algorithm name is invalid; the message names the fix."""


@dataclasses.dataclass(frozen=True)
class Config:
    """Everything one run needs. Field comments are the `--help` of `--set` keys."""

    env: str = "humanoid_long_thigh"  # learner env (a registered variant)
    algo: str = "guitar"  # guitar | filter | mm | bc | bc_mix
    preset: str = "cpu"  # cpu | paper
    solver: str = "sac"  # policy solver of the IRL loop: sac | ppo
    seed: int = 0  # first seed; seeds run vmapped in one process
    seeds: int = 1  # number of seeds
    total_env_steps: int = 1_000_000  # actor env steps of the solver, per seed
    num_envs: int = 16  # parallel envs of the solver
    reset: str = "start"  # solver reset distribution: start | expert | offline | mix
    reset_mode: str = "state"  # state (set qpos/qvel) | bc_rollin (roll a BC policy in; no generative model)
    # How the solver's envs reset when episodes end (TrainEnv's auto_reset): "chunks", "pool" or
    # "auto": chunks on a CPU or with seeds > 1 (vmapped, a lax.cond runs both branches, and the
    # pool would redraw on every solver step, its learner episodes' on every env step), the pool on
    # a GPU with one seed (0.96x Brax's wrappers' env steps/s against 0.87x with chunks, Ant, 4,096
    # envs, H200). load_config makes it concrete.
    auto_reset: str = "auto"
    alpha: float = 0.5  # probability that a reset uses the reset distribution instead of the start
    expert_data: str = ""  # dataset setting of expert (s, a) (guitar_jax.data settings)
    offline_data: str = ""  # dataset setting of offline (s, a) from a realizable policy
    expert_policy: str = ""  # shipped policy name for the expert reference line
    realizable_policy: str = ""  # shipped policy name of pi* on the learner env (reference line)
    disc_every: int = 10_000  # solver env steps between discriminator updates
    learner_trajectories: int = 4  # learner episodes from the start distribution per disc update
    # Where the discriminator's learner samples come from (irl/loop.py): "episodes" (the paper's
    # learner_trajectories episodes after the solver calls) or, with PPO, "rollout" (envs of the
    # PPO batch that reset to the start distribution only, as many as give learner_trajectories
    # * H samples per update; no separate sequential episodes).
    learner_source: str = "episodes"
    # Whether the task's terminations (a fall; a maze's success) end the learner's episodes, in the
    # solver's envs and in the discriminator's learner episodes; false: a fixed horizon H (the
    # paper's analysis; seals drops terminations for IRL). r = -f has a free offset, so a
    # terminating learner is paid for dying while its rewards are negative (Ant, cpu preset: its
    # episodes fell from 55 to 16 steps), but the fixed horizon learnt no better on Ant and worse
    # on humanoid_long_thigh at 1M PPO steps (2026-12-18), so the default keeps the terminations,
    # as the public code does. Evaluation always uses the task's terminations.
    learner_terminations: bool = True
    # The offset of the learner's reward, which the discriminator's loss leaves free: "none" (r = -f,
    # the paper's) or "learner_max" (r = c - f, c = the new f's highest cost on the learner samples of
    # its update, so every learner sample earns >= 0 and a fall, earning 0 from then on, never pays:
    # a termination counts as the worst state the learner was seen in). Only terminations feel the
    # offset. configs/envs.toml turns it on for the locomotion settings (ant_long_legs, cpu preset:
    # GUITAR 2.2 -> 326, MM 7.3 -> 669, 2026-12-18); a maze's success is a termination, so the mazes
    # keep "none", as does a run folder saved before the key existed.
    reward_shift: str = "none"
    eval_every: int = 50_000  # solver env steps between evaluations
    eval_episodes: int = 10  # episodes per evaluation
    # Episodes per policy of the run's one-off reference returns (random, expert, pi*, BC), from
    # which "90% of pi*" targets and the curves' reference lines are read: more than eval_episodes,
    # as a humanoid pi* falls in ~1/5 of its episodes (returns ~10,000 or ~3,000), so 4 episodes
    # put the reference's standard error at 14% and 32 at 5% (humanoid_long_thigh, 2026-12-21,
    # benchmarks/reference_episodes.py).
    reference_episodes: int = 32
    rollin_states: int = 20_000  # reset-buffer size of BC roll-in states (reset_mode=bc_rollin)
    checkpoint_every: int = 1  # evaluations between checkpoints
    disc: DiscriminatorConfig = DiscriminatorConfig()
    sac: SACConfig = SACConfig()
    ppo: PPOConfig = PPOConfig()
    bc: BCConfig = BCConfig()

    def validate(self) -> "Config":
        import guitar_jax as gj

        if self.env not in gj.list_envs():
            raise ConfigError(f"env '{self.env}' is unknown; valid envs: {', '.join(gj.list_envs())}")
        _one_of("algo", self.algo, ALGOS)
        _one_of("solver", self.solver, ("sac", "ppo"))
        _one_of("reset", self.reset, RESETS)
        _one_of("reset_mode", self.reset_mode, ("state", "bc_rollin"))
        _one_of("auto_reset", self.auto_reset, TrainEnv.AUTO_RESETS)
        _one_of("learner_source", self.learner_source, ("episodes", "rollout"))
        _one_of("reward_shift", self.reward_shift, ("none", "learner_max"))
        if self.learner_source == "rollout" and self.solver != "ppo":
            raise ConfigError("learner_source 'rollout' needs solver 'ppo' (SAC's calls are too short to carry "
                              "learner episodes); set learner_source=episodes or solver=ppo")
        if not 0.0 <= self.alpha <= 1.0:
            raise ConfigError(f"alpha must lie in [0, 1] (probability of a reset-distribution reset), got {self.alpha}")
        for name in ("seeds", "total_env_steps", "num_envs", "disc_every", "learner_trajectories", "eval_every",
                     "eval_episodes", "reference_episodes", "rollin_states", "checkpoint_every"):
            if getattr(self, name) <= 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.algo != "bc" and not self.expert_data:
            raise ConfigError(f"expert_data is empty for env '{self.env}': set it in configs/envs.toml or with --set")
        if self.reset in ("offline", "mix") or self.algo == "bc_mix":
            if not self.offline_data:
                raise ConfigError(f"reset '{self.reset}' / algo '{self.algo}' needs offline_data; set --set offline_data=...")
        for name in ("sac", "ppo"):
            section = getattr(self, name)
            try:
                section.validate()
            except ValueError as err:  # "PPOConfig.x must ..." -> "ppo.x must ...", the key as --set spells it
                raise ConfigError(str(err).replace(f"{type(section).__name__}.", f"{name}.", 1)) from None
        return self

    def to_dict(self) -> dict:
        return _to_dict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)


def _one_of(name, value, allowed):
    if value not in allowed:
        raise ConfigError(f"{name} '{value}' is unknown; valid values: {', '.join(allowed)}")


def _to_dict(obj) -> dict:
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        out[f.name] = _to_dict(v) if dataclasses.is_dataclass(v) else (list(v) if isinstance(v, tuple) else v)
    return out


def valid_keys(obj=None, prefix: str = "") -> list[str]:
    """Every dotted key `--set` accepts."""
    obj = Config() if obj is None else obj
    keys = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        keys += valid_keys(v, f"{prefix}{f.name}.") if dataclasses.is_dataclass(v) else [prefix + f.name]
    return keys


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
    _one_of("algo", algo, ALGOS)
    if preset not in presets():
        raise ConfigError(f"preset '{preset}' is unknown; valid presets: {', '.join(presets())}")
    cfg = Config(env=env, algo=algo, preset=preset)
    layers = [(root / "base.toml", _read(root / "base.toml")),
              (root / "presets" / f"{preset}.toml", _read(root / "presets" / f"{preset}.toml"))]
    envs_table = _read(root / "envs.toml")
    import guitar_jax as gj
    if env not in gj.list_envs():
        raise ConfigError(f"env '{env}' is unknown; valid envs: {', '.join(gj.list_envs())}")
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
    cfg = cfg.validate()
    # A run records the concrete mode: its checkpoints hold that env-state layout (the pool's pending
    # states or none), so a resume on another backend restores the same one.
    return dataclasses.replace(cfg, auto_reset=resolved_auto_reset(cfg))


def resolved_auto_reset(cfg: Config) -> str:
    """cfg.auto_reset with "auto" made concrete: "chunks" on a CPU or for seeds > 1 (vmapped, a
    lax.cond runs both branches, so the pool would redraw every (solver or learner) step), else "pool"."""
    if cfg.auto_reset != "auto":
        return cfg.auto_reset
    return "chunks" if cfg.seeds > 1 else backend_auto_reset()


def config_from_dict(saved: dict, source: str = "config.json") -> Config:
    """The Config written by `Config.to_json` (a run folder's config.json), validated."""
    flat = _flatten(saved)
    # Runs saved before the key existed (2026-12-18) ended their learners' episodes on terminations.
    flat.setdefault("learner_terminations", True)
    return apply_overrides(Config(), flat, source=source).validate()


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
