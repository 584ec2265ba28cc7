"""Where the package finds its data folders (`envs/`, `configs/`) and its cache."""

import os
from pathlib import Path

_PKG = Path(__file__).resolve().parent


def data_dir(kind: str) -> Path:
    """The folder of variant specs (`kind="envs"`) or presets (`kind="configs"`).

    A wheel carries them under `guitar_jax/_data/`; a source checkout (editable install) has them
    at the top level of the repository.
    """
    for candidate in (_PKG / "_data" / kind, _PKG.parent / kind):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"guitar_jax data folder '{kind}/' not found next to {_PKG}; reinstall the package "
        "(pip install guitar_jax) so that its specs and presets are present."
    )


def env_names() -> list[str]:
    """Names of the registered env variants: the specs `envs/<name>.toml`."""
    return sorted(p.stem for p in data_dir("envs").glob("*.toml"))


def cache_dir() -> Path:
    """User cache for generated datasets; override with GUITAR_JAX_CACHE."""
    root = os.environ.get("GUITAR_JAX_CACHE")
    if root:
        path = Path(root)
    else:
        path = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "guitar_jax"
    path.mkdir(parents=True, exist_ok=True)
    return path
