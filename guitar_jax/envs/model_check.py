"""The one check that states or data recorded on one model are used with an env of the same model."""


class ModelMismatchError(ValueError):
    """States or data recorded on one model are used with an env of another."""


def check_model(what: str, source_env: str, source_fp: str, env, *, nq: int, nv: int,
                obs_size: int | None = None, action_size: int | None = None, same_model: bool = True,
                fix: str | None = None) -> None:
    """Refuses `what` (recorded on env `source_env` of fingerprint `source_fp`) for `env`.

    Args:
      what: what is checked, as the message's subject ("dataset", "reset buffer").
      source_env / source_fp: the registry name and model fingerprint it was recorded on.
      env: an env with `name`, `fingerprint`, `nq`, `nv` (and `observation_size`, `action_size`
        where `obs_size` / `action_size` are given).
      nq / nv / obs_size / action_size: the recorded sizes; None skips a size.
      same_model: also require the same fingerprint; off only for data used through obs/action
        alone that is deliberately from another model of the same sizes.
      fix: the message's last sentence; by default "use {what} recorded on '{env.name}'".

    Raises:
      ModelMismatchError: naming both models and every quantity that differs.
    """
    problems = ["model fingerprint"] if same_model and source_fp != env.fingerprint else []
    for label, mine, theirs in (("nq", nq, env.nq), ("nv", nv, env.nv),
                                ("observation size", obs_size, getattr(env, "observation_size", None)),
                                ("action size", action_size, getattr(env, "action_size", None))):
        if mine is not None and int(mine) != int(theirs):
            problems.append(f"{label} {mine} vs {theirs}")
    if problems:
        raise ModelMismatchError(
            f"{what} recorded on env '{source_env}' (model {source_fp}, nq {nq}, nv {nv}) does not match env "
            f"'{env.name}' (model {env.fingerprint}, nq {env.nq}, nv {env.nv}): differs in {', '.join(problems)}. "
            f"{fix or f'Use {what} recorded on {env.name!r}.'}")
