"""Types shared across modules: one Transition for rollouts, replay and datasets."""

import flax.struct
import jax


@flax.struct.dataclass
class Transition:
    """One environment step, as stored in replay, rollouts and datasets.

    Leaves carry any leading batch/time axes; per step:
      obs: [obs] observation the action was chosen at.
      action: [act] action actually executed, in [-1, 1].
      reward: [] ground-truth env reward (relabelled by a reward_fn where one is given).
      discount: [] 0.0 where the episode terminated (not merely truncated), else 1.0.
      next_obs: [obs] observation after the step, before any auto-reset.
      truncation: [] 1.0 where the episode ended by its time limit.
    """

    obs: jax.Array
    action: jax.Array
    reward: jax.Array
    discount: jax.Array
    next_obs: jax.Array
    truncation: jax.Array
