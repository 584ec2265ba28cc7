"""The one check that states or data recorded on one model are used with an env of the same model."""


class ModelMismatchError(ValueError):
    """States or data recorded on one model are used with an env of another."""


def check_model(what: str, source_env: str, source_fp: str, nq: int, nv: int, env) -> None:
    """Refuses `what` (recorded on env `source_env`, fingerprint `source_fp`) for `env`."""
    if (nq, nv) != (env.nq, env.nv):
        raise ModelMismatchError(
            f"{what} was recorded on '{source_env}' (nq={nq}, nv={nv}) but the env is '{env.name}' "
            f"(nq={env.nq}, nv={env.nv}): the models differ; use data recorded on '{env.name}'.")
    if source_fp != env.fingerprint:
        raise ModelMismatchError(
            f"{what} was recorded on '{source_env}' (model fingerprint {source_fp}) but the env is "
            f"'{env.name}' (fingerprint {env.fingerprint}): the models differ (bodies, joints or geoms); "
            f"use data recorded on '{env.name}' or an env of the same model.")
