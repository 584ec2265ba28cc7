"""Optimisers of the paper: (optimistic) Adam with an optional linear learning-rate decay."""

import optax


def make_optimizer(
    learning_rate: float,
    *,
    decay_steps: int | None = None,
    optimistic: bool = True,
    final_fraction: float = 0.0,
    max_grad_norm: float | None = None,
) -> optax.GradientTransformation:
    """Adam, optimistic (Daskalakis et al. 2018) by default, as used for actor, critic and f.

    Args:
      learning_rate: initial step size.
      decay_steps: when given, the step size falls linearly to `final_fraction * learning_rate`
        over this many updates (the paper's linear schedule), then stays there.
      optimistic: optimistic Adam (u_t = -lr r_t - lr (r_t - r_{t-1})) instead of plain Adam.
      final_fraction: end point of the linear decay, as a fraction of `learning_rate`.
      max_grad_norm: optional global-norm gradient clipping applied first.
    """
    if learning_rate <= 0:
        raise ValueError(f"learning_rate must be > 0, got {learning_rate}")
    lr = (
        optax.linear_schedule(learning_rate, learning_rate * final_fraction, decay_steps)
        if decay_steps
        else learning_rate
    )
    if optimistic:
        # alpha = beta = 1: the classic optimistic step x_{t+1} = x_t - 2 lr r_t + lr r_{t-1}, with
        # r_t Adam's bias-corrected m_t / (sqrt(v_t) + eps) as in Daskalakis et al.'s OAdam (the
        # paper's citation). optax defaults to a Nesterov first moment, another method: off.
        # As in optax, the first step has r_0 = r_1 (a plain Adam step).
        opt = optax.optimistic_adam_v2(lr, alpha=1.0, beta=1.0, nesterov=False)
    else:
        opt = optax.adam(lr)
    if max_grad_norm:
        opt = optax.chain(optax.clip_by_global_norm(max_grad_norm), opt)
    return opt
