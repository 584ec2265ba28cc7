"""The run's config: its schema (`schema.py`) and its loading from TOML layers and `--set` (`load.py`).

Standard library only (and `guitar_jax.paths`): every layer of the package may import it.
"""

from guitar_jax.config.load import (apply_overrides, check_env, config_from_dict, diff, irl_settings, key_help,
                                    load_config, parse_sets, presets, valid_keys)
from guitar_jax.config.schema import (ALGOS, AUTO_RESETS, RESETS, BCConfig, Config, ConfigError, DiscriminatorConfig,
                                      PPOConfig, SACConfig, SOLVERS, TD3BCConfig)

__all__ = ["ALGOS", "AUTO_RESETS", "BCConfig", "Config", "ConfigError", "DiscriminatorConfig", "PPOConfig", "RESETS",
           "SACConfig", "SOLVERS", "TD3BCConfig", "apply_overrides", "check_env", "config_from_dict", "diff", "irl_settings", "key_help",
           "load_config", "parse_sets", "presets", "valid_keys"]
