"""guitar_jax: GUITAR and its baselines for inverse RL under misspecification, on MuJoCo MJX.

    import guitar_jax as gj
    env = gj.make_env("ant_long_legs")
    cfg = gj.load_config("guitar", env="ant_long_legs", overrides={"sac.batch_size": 512})
    algo = gj.irl.make(cfg, env, expert=expert_ds, resets=gj.resets.from_dataset(offline_ds, env))

Importing the package changes no state of the process. `gj.prefer_eigen_dots()`, called before
the first JAX computation, opts into XLA:CPU's Eigen dots (faster at this package's sizes; the
main job `python -m guitar_jax.run` calls it).
"""

from guitar_jax.version import __version__
from guitar_jax._quiet_import import import_mjx_quietly

import_mjx_quietly()  # before brax or our envs import it

from guitar_jax import agents, checkpoint, config, data, envs, evaluate, experiment, irl, plots, resets  # noqa: E402
from guitar_jax._xla_flags import prefer_eigen_dots  # noqa: E402
from guitar_jax.config import load_config  # noqa: E402
from guitar_jax.envs import list_envs, make_env  # noqa: E402

__all__ = ["__version__", "agents", "checkpoint", "config", "data", "envs", "evaluate", "experiment", "irl",
           "list_envs", "load_config", "make_env", "plots", "prefer_eigen_dots", "resets"]
