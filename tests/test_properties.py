"""Property-based tests (hypothesis): config parsing and overrides, the reset buffer and TrainEnv.

The jitted env functions are built once per shape (module fixtures) and examples vary values, not
shapes, so examples do not recompile; the one exception is alpha, a constant of TrainEnv, drawn
from a coarse grid against a physics-free stub. Example counts are small: the file takes ~25 s on
2 cores with a warm XLA cache.
"""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import guitar_jax as gj
from guitar_jax.config import (Config, ConfigError, apply_overrides, config_from_dict, diff, load_config, parse_sets,
                               valid_keys)
from guitar_jax.envs.wrapper import TrainEnv
from guitar_jax.resets import ResetBuffer

# No example database in the repository; fixtures are shared across examples on purpose.
FAST = settings(max_examples=25, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
ENV_EXAMPLES = settings(FAST, max_examples=8)

KEYS = valid_keys()
SECTIONS = ("sac", "ppo", "disc", "bc")


def _flat(cfg) -> dict:
    out = {}
    for k, v in cfg.to_dict().items():
        if isinstance(v, dict):
            out.update({f"{k}.{kk}": vv for kk, vv in v.items()})
        else:
            out[k] = v
    return out


DEFAULTS = _flat(Config())
INT_KEYS = sorted(k for k, v in DEFAULTS.items() if isinstance(v, int) and not isinstance(v, bool))
FLOAT_KEYS = sorted(k for k, v in DEFAULTS.items() if isinstance(v, float))
BOOL_KEYS = sorted(k for k, v in DEFAULTS.items() if isinstance(v, bool))
# disc.* and bc.* check their ranges as soon as they are set (__post_init__); the top level, sac.*
# and ppo.* check them in Config.validate(). Type coercion alone is tested on the latter.
UNCHECKED = lambda keys: [k for k in keys if not k.startswith(("disc.", "bc."))]
SIZES = ("seeds", "total_env_steps", "num_envs", "disc_every", "learner_trajectories", "eval_every",
         "eval_episodes", "reference_episodes", "rollin_states", "checkpoint_every")

text_no_eq = st.text(st.characters(exclude_characters="=", exclude_categories=("Cs",)), min_size=1, max_size=12)


def base_config():
    return load_config("mm", "pointmass", "cpu")


# ------------------------------------------------------------------------------------ parse_sets


@FAST
@given(st.dictionaries(st.sampled_from(KEYS), st.text(max_size=12), max_size=6))
def test_parse_sets_round_trips_key_value_pairs(pairs):
    assert parse_sets([f"{k}={v}" for k, v in pairs.items()]) == pairs


@FAST
@given(text_no_eq)
def test_parse_sets_refuses_an_item_without_equals_and_lists_the_keys(item):
    with pytest.raises(ConfigError, match="--set expects key=value") as err:
        parse_sets([item])
    assert "valid keys: " + ", ".join(KEYS) in str(err.value)


# ------------------------------------------------------------------------------------ coercion


@FAST
@given(st.sampled_from(UNCHECKED(INT_KEYS)), st.integers(-10**12, 10**12))
def test_int_values_round_trip_as_text(key, value):
    for text in (str(value), f" {value} ", f"{value}.0"):
        assert _flat(apply_overrides(Config(), parse_sets([f"{key}={text}"])))[key] == value


@FAST
@given(st.sampled_from(UNCHECKED(FLOAT_KEYS)), st.floats(allow_nan=False, allow_infinity=False, width=64))
def test_float_values_round_trip_as_text(key, value):
    got = _flat(apply_overrides(Config(), {key: repr(value)}))[key]
    assert type(got) is float and got == value
    got = _flat(apply_overrides(Config(), {key: value}))[key]  # a TOML number
    assert type(got) is float and got == value


@FAST
@given(st.sampled_from(UNCHECKED(FLOAT_KEYS)), st.integers(-10**6, 10**6))
def test_ints_become_floats_for_float_keys(key, value):
    got = _flat(apply_overrides(Config(), {key: str(value)}))[key]
    assert type(got) is float and got == float(value)


@FAST
@given(st.sampled_from(INT_KEYS), st.floats(allow_nan=False, allow_infinity=False).filter(lambda x: not x.is_integer()))
def test_non_integral_numbers_are_refused_for_int_keys(key, value):
    with pytest.raises(ConfigError, match=f"{key.split('.')[-1]} must be an integer"):
        apply_overrides(Config(), {key: repr(value)})


@FAST
@given(st.sampled_from(INT_KEYS + FLOAT_KEYS + BOOL_KEYS),
       st.text(st.characters(categories=("Ll", "Lu")), min_size=1, max_size=8))
def test_words_are_refused_for_number_and_bool_keys(key, word):
    assume(word.lower() not in ("none", "null", "nan", "infinity", "true", "false"))
    with pytest.raises(ConfigError, match="must be (an integer|a number|true or false)"):
        apply_overrides(Config(), {key: word})


@FAST
@given(st.sampled_from(UNCHECKED(BOOL_KEYS)), st.booleans())
def test_bools_round_trip_as_text(key, value):
    assert _flat(apply_overrides(Config(), {key: "true" if value else "false"}))[key] is value
    with pytest.raises(ConfigError, match="must be true or false"):
        apply_overrides(Config(), {key: str(int(value))})


# ------------------------------------------------------------------------------------ unknown keys


identifier = st.from_regex(r"[a-z][a-z_]{0,10}", fullmatch=True)


@FAST
@given(st.one_of(identifier, st.tuples(st.sampled_from(SECTIONS), identifier).map(".".join)))
def test_unknown_keys_are_refused_naming_the_valid_keys(key):
    assume(key not in KEYS and key not in SECTIONS)
    with pytest.raises(ConfigError) as err:
        apply_overrides(Config(), {key: "1"})
    msg = str(err.value)
    assert f"unknown key '{key}'" in msg and "valid keys: " + ", ".join(KEYS) in msg


# ------------------------------------------------------------------------------------ ranges


@FAST
@given(st.one_of(st.floats(max_value=-1e-9, allow_infinity=False, allow_nan=False),
                 st.floats(min_value=1 + 1e-9, allow_infinity=False, allow_nan=False)))
def test_alpha_outside_the_unit_interval_is_refused(alpha):
    with pytest.raises(ConfigError, match=r"alpha must lie in \[0, 1\]"):
        load_config("mm", "pointmass", "cpu", {"alpha": repr(alpha)})


@FAST
@given(st.floats(0.0, 1.0))
def test_alpha_in_the_unit_interval_is_kept(alpha):
    assert load_config("mm", "pointmass", "cpu", {"alpha": repr(alpha)}).alpha == alpha


@FAST
@given(st.sampled_from(SIZES), st.integers(-10**9, 0))
def test_non_positive_sizes_are_refused(name, value):
    with pytest.raises(ConfigError, match=f"{name} must be > 0, got {value}"):
        load_config("mm", "pointmass", "cpu", {name: str(value)})


# ------------------------------------------------------------------------------------ round trips


overrides = st.fixed_dictionaries({}, optional={
    "seed": st.integers(0, 2**31 - 1),
    "seeds": st.integers(1, 64),
    "num_envs": st.integers(1, 4096),
    "alpha": st.floats(0.0, 1.0),
    "eval_episodes": st.integers(1, 100),
    "reference_episodes": st.integers(1, 100),
    "disc.lr": st.floats(1e-8, 1.0),
    "disc.gp_coef": st.floats(0.0, 100.0),
    "disc.hidden": st.lists(st.integers(1, 512), max_size=3).map(tuple),
    "ppo.learning_rate": st.floats(1e-8, 1.0),
    "ppo.normalize_observations": st.booleans(),
    "bc.steps": st.integers(1, 10**6),
    "learner_terminations": st.booleans(),
    "reward_shift": st.sampled_from(["none", "learner_max"]),
})


def test_config_saved_before_learner_terminations_keeps_its_terminations():
    """A run folder written before the key existed resumes as it ran, its learners' episodes
    ending on terminations, whatever the default of the key becomes."""
    saved = json.loads(apply_overrides(base_config(), {"learner_terminations": False}).to_json())
    assert saved.pop("learner_terminations") is False
    assert config_from_dict(saved).learner_terminations is True


def test_locomotion_settings_shift_the_reward_and_mazes_do_not():
    """configs/envs.toml: a fall must not pay (reward_shift learner_max) on the locomotion settings;
    a maze's termination is its success, so the mazes keep r = -f; so does an old run folder."""
    for env in ("ant_long_legs", "humanoid_long_thigh", "ant", "humanoid", "hopper"):
        assert load_config("guitar", env, "cpu").reward_shift == "learner_max", env
    for env in ("antmaze_block", "antmaze_time", "pointmass"):
        assert load_config("guitar", env, "cpu").reward_shift == "none", env
    saved = json.loads(load_config("guitar", "ant_long_legs", "cpu").to_json())
    saved.pop("reward_shift")
    assert config_from_dict(saved).reward_shift == "none"


@pytest.mark.parametrize("env", ["ant_long_legs", "humanoid_long_thigh", "ant", "humanoid", "hopper"])
def test_paper_preset_is_the_papers_protocol_on_every_locomotion_setting(env):
    """configs/presets/paper.toml: r = -f (the cpu/gpu presets' shift is a departure), SAC with SB3's
    conventions (actor on the just-updated critics, no observation normalisation, gSDE) at UTD 1."""
    for algo in ("guitar", "mm", "filter"):
        cfg = load_config(algo, env, "paper")
        assert cfg.reward_shift == "none", (env, algo)
        assert cfg.solver == "sac" and cfg.sac.actor_uses_updated_critic and cfg.sac.gsde, (env, algo)
        assert not cfg.sac.normalize_observations, (env, algo)
        assert cfg.sac.grad_steps == cfg.sac.train_freq * cfg.num_envs, (env, algo)
        # SB3 at Table 1's train freq: one env, 64 steps then 64 gradient steps, so gSDE's matrix
        # is redrawn every 64 env steps (test_gsde checks the collector holds it that long).
        assert (cfg.num_envs, cfg.sac.train_freq, cfg.sac.grad_steps) == (1, 64, 64), (env, algo)


@pytest.mark.parametrize("env", ["antmaze_block", "antmaze_time"])
def test_paper_preset_solves_the_mazes_with_td3bc(env):
    """The paper's maze optimiser is TD3+BC with its defaults (appendix E), at the UTD 1 of the
    MuJoCo SAC; r = -f; evaluations of 25 episodes every 25k steps."""
    for algo in ("guitar", "mm", "filter"):
        cfg = load_config(algo, env, "paper")
        assert cfg.solver == "td3bc" and cfg.reward_shift == "none", (env, algo)
        t = cfg.td3bc
        assert (t.actor_lr, t.critic_lr, t.batch_size, t.gamma, t.tau) == (3e-4, 3e-4, 256, 0.99, 0.005)
        assert (t.policy_noise, t.noise_clip, t.policy_delay, t.alpha) == (0.2, 0.5, 2, 2.5)
        assert t.grad_steps == t.train_freq * cfg.num_envs
        assert (cfg.eval_every, cfg.eval_episodes, cfg.alpha) == (25_000, 25, 0.0 if algo == "mm" else 1.0)


@pytest.mark.slow
def test_gpu_preset_loads_for_every_setting_and_its_learner_samples_fit_the_ppo_batch():
    """configs/presets/gpu.toml (PPO on 4,096 envs, learner_source rollout): every setting and
    algorithm loads, and the start-only envs that carry the learner samples stay within
    num_envs / 32 (irl.make would refuse the config otherwise); the humanoids take envs.toml's
    Brax Humanoid layout."""
    from guitar_jax.config import ALGOS, irl_settings, presets
    from guitar_jax.irl.loop import rollout_learner_envs, solver_calls_per_disc_update

    assert "gpu" in presets()
    assert len(irl_settings()) == 8
    for env in irl_settings():
        for algo in ALGOS:
            load_config(algo, env, "gpu")
        cfg = load_config("guitar", env, "gpu")
        assert cfg.solver == "ppo" and cfg.learner_source == "rollout", env
        calls = solver_calls_per_disc_update(cfg)
        assert 0 < rollout_learner_envs(cfg, calls, gj.make_env(env).episode_length) <= cfg.num_envs // 32, env
    humanoid = load_config("guitar", "humanoid_long_thigh", "gpu")
    assert (humanoid.num_envs, humanoid.ppo.unroll_length, humanoid.ppo.reward_scale) == (2048, 10, 0.1)


@FAST
@given(overrides)
def test_config_round_trips_through_json_and_diff_names_the_changes(over):
    base = base_config()
    cfg = apply_overrides(base, over).validate()
    assert config_from_dict(json.loads(cfg.to_json())) == cfg
    flat = _flat(cfg)
    for k, v in over.items():
        assert flat[k] == (list(v) if isinstance(v, tuple) else v)
    changed = {k for k, v in over.items() if _flat(base)[k] != (list(v) if isinstance(v, tuple) else v)}
    assert set(diff(base, cfg)) == changed
    # the same overrides given as --set text (as a shell would pass them) give the same config
    texts = [f"{k}={_as_text(v)}" for k, v in over.items()]
    assert apply_overrides(base, parse_sets(texts)).validate() == cfg


def _as_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, tuple):
        return json.dumps(list(v))
    if isinstance(v, str):  # a word, as a shell passes it
        return v
    return repr(v)


# ------------------------------------------------------------------------------------ reset buffer


N_ROWS = 7
B_MIX = 1024


@pytest.fixture(scope="module")
def env():
    return gj.make_env("pointmass")  # H = 100, never terminates


def make_buffer(env, t, seed=0):
    """N_ROWS states whose qpos[:, 0] is the row index (so a sample names its row), times t."""
    rng = np.random.default_rng(seed)
    qpos = rng.uniform(-0.5, 0.5, (N_ROWS, env.nq))
    qpos[:, 0] = np.arange(N_ROWS)
    return ResetBuffer.create(env, qpos, rng.uniform(-1, 1, (N_ROWS, env.nv)), t=np.asarray(t),
                              goal=rng.uniform(-1, 1, (N_ROWS, env.goal_size)))


@pytest.fixture(scope="module")
def sample_many():
    return jax.jit(lambda buf, key: jax.vmap(buf.sample)(jax.random.split(key, 256)))


@ENV_EXAMPLES
@given(seed=st.integers(0, 2**31 - 1), t=st.lists(st.integers(0, 99), min_size=N_ROWS, max_size=N_ROWS))
def test_buffer_samples_are_whole_rows_in_range(env, sample_many, seed, t):
    buf = make_buffer(env, t, seed)
    qpos, qvel, ts, goal = (np.asarray(x) for x in sample_many(buf, jax.random.key(seed)))
    rows = qpos[:, 0].astype(int)
    assert np.all(qpos[:, 0] == rows) and rows.min() >= 0 and rows.max() < N_ROWS
    np.testing.assert_array_equal(qpos, np.asarray(buf.qpos)[rows])
    np.testing.assert_array_equal(qvel, np.asarray(buf.qvel)[rows])
    np.testing.assert_array_equal(ts, np.asarray(buf.t)[rows])
    np.testing.assert_array_equal(goal, np.asarray(buf.goal)[rows])
    assert len(set(rows)) > 1  # 256 uniform draws from 7 rows hit more than one


@FAST
@given(st.lists(st.integers(-50, 150), min_size=N_ROWS, max_size=N_ROWS))
def test_buffer_refuses_negative_times(env, t):
    if min(t) < 0:
        with pytest.raises(ValueError, match="t must be >= 0"):
            make_buffer(env, t)
    else:
        assert np.array_equal(np.asarray(make_buffer(env, t).t), t)


@pytest.fixture(scope="module")
def episode_ends(env):
    """(B=16 envs reset to buffer states with alpha=1, stepped H times) -> the first step (1-based)
    at which each env's episode ended, and its t right after the reset. Compiled once."""
    H = env.episode_length

    @jax.jit
    def run(buf, key):
        v = TrainEnv(env, 16, buf, alpha=1.0)  # buf's arrays are traced: new values, no new compile
        s = v.reset(key)

        def body(s, _):
            s = v.step(s, jnp.zeros((16, env.action_size)))
            return s, (s.done, s.info["truncation"])

        _, (done, trunc) = jax.lax.scan(body, s, None, length=H)
        first = jnp.argmax(done > 0, axis=0) + 1
        return s.info["t"], first, done.sum(0), trunc[first - 1, jnp.arange(16)]

    return run


@pytest.mark.slow
@ENV_EXAMPLES
@given(seed=st.integers(0, 2**31 - 1), t=st.lists(st.integers(0, 99), min_size=N_ROWS, max_size=N_ROWS))
def test_reset_to_time_t_leaves_h_minus_t_steps(env, episode_ends, seed, t):
    t0, first_end, n_ends, truncated = (np.asarray(x) for x in episode_ends(make_buffer(env, t, seed),
                                                                          jax.random.key(seed)))
    H = env.episode_length
    assert set(t0) <= set(t)
    np.testing.assert_array_equal(first_end, H - t0)  # H - t steps remain, exactly
    np.testing.assert_array_equal(truncated, 1.0)  # and the episode ends by the time limit
    assert np.all(n_ends >= 1)


class _NoPhysics:
    """The env with reset_to returning its chosen (qpos, t) instead of running mjx.forward."""

    def __init__(self, env):
        self._env = env

    def __getattr__(self, name):
        return getattr(self._env, name)

    def reset_to(self, qpos, qvel, t, rng, goal=None):
        return qpos, t


@pytest.fixture(scope="module")
def reset_choices(env):
    """alpha -> jitted (qpos, t) of B_MIX resets drawn by TrainEnv's own per-env reset choice, with
    the physics of the reset stubbed out (_NoPhysics) so that each alpha, a constant of the wrapper,
    compiles in well under a second. The full path with physics: tests/test_resets.py."""
    buf = make_buffer(env, [5] * N_ROWS)
    cache = {}

    def get(alpha):
        if alpha not in cache:
            venv = TrainEnv(env, B_MIX, buf, alpha=alpha)
            venv.env = _NoPhysics(env)
            cache[alpha] = jax.jit(lambda key: jax.vmap(venv._reset_one)(jax.random.split(key, B_MIX)))
        return cache[alpha]

    return get, np.asarray(buf.qpos)


@pytest.mark.slow
@settings(FAST, max_examples=8, derandomize=True)
@given(alpha=st.integers(0, 10).map(lambda i: i / 10), seed=st.integers(0, 2**31 - 1))  # <= 8 compiles
def test_share_of_buffer_resets_is_alpha(env, reset_choices, alpha, seed):
    get, buf_rows = reset_choices
    qpos, t = (np.asarray(x) for x in get(alpha)(jax.random.key(seed)))
    from_buffer = t == 5  # start states have t = 0
    in_buffer = (qpos[:, None, :] == buf_rows[None]).all(-1).any(-1)
    np.testing.assert_array_equal(from_buffer, in_buffer)  # a buffer reset is a whole buffer row
    share = from_buffer.mean()
    sigma = math.sqrt(alpha * (1 - alpha) / B_MIX)
    assert abs(share - alpha) <= 5 * sigma + 1e-12, (share, alpha, sigma)  # exact at alpha 0 and 1


@pytest.mark.parametrize("env", ["antmaze_block", "antmaze_time", "ant_long_legs", "humanoid_long_thigh", "ant",
                                 "humanoid", "hopper"])
def test_paper_preset_bc_baseline_per_setting(env):
    """The paper's maze BC is "the TD3+BC optimizer for 500,000 steps while zeroing out the
    component of the actor update that depends on rewards" (appendix E); the locomotion BC stays
    the 300k-step likelihood BC. The cpu preset keeps the likelihood BC everywhere."""
    maze = env.startswith("antmaze")
    for algo in ("bc", "bc_mix", "guitar"):  # guitar: its BC reference return
        bc = load_config(algo, env, "paper").bc
        assert (bc.method, bc.steps) == (("td3bc", 500_000) if maze else ("likelihood", 300_000)), (env, algo)
        assert load_config(algo, env, "cpu").bc.method == "likelihood", (env, algo)
