"""Carrying an expert's PPO training over several processes (e.g. GPU calls of a few minutes each).

What carries over: policy and value params, the optimiser state, the PRNG key and the step
counters; the env batch is reset when training resumes (PPO keeps no replay buffer, so nothing
else is lost), which keeps the file small (3.3 MB for the maze recipes, against ~250 MB with
4,096 MJX env states of 60 KB each). Files: <dir>/<name>.ppo-state.msgpack and, beside it, <name>.ppo-state.json
(env fingerprint, env steps, wall-clock and calls so far), both written to a temporary file and
renamed, so an interrupted save leaves the previous pair intact.
"""

from __future__ import annotations

import json
from pathlib import Path

import flax.serialization
import jax

SUFFIX = ".ppo-state"


def paths(directory: Path, name: str) -> tuple[Path, Path]:
    return directory / f"{name}{SUFFIX}.msgpack", directory / f"{name}{SUFFIX}.json"


def _carried(state) -> dict:
    return {"policy": state.policy, "value": state.value, "opt": state.opt, "key": jax.random.key_data(state.key),
            "env_steps": state.env_steps, "updates": state.updates}


def _write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def save(directory: Path, name: str, state, record: dict) -> Path:
    """Writes the carried part of PPO `state` and `record` (JSON-able; fingerprint, wall_clock_s, calls)."""
    directory.mkdir(parents=True, exist_ok=True)
    blob, meta = paths(directory, name)
    _write(blob, flax.serialization.to_bytes(jax.device_get(_carried(state))))
    _write(meta, (json.dumps({**record, "env_steps": int(state.env_steps)}, indent=2) + "\n").encode())
    return blob


def load(directory: Path, name: str, state, fingerprint: str, ppo: dict | None = None):
    """(state with the carried part replaced, record), or (state, None) when `directory` holds none.

    ppo: the PPO hyperparameters of this call (JSON-able); a state saved under others (e.g. another
    activation, whose params have the same shapes) is refused, the differing fields named.
    Raises ValueError naming the file when it is unreadable, or was written for another env model.
    """
    blob, meta = paths(directory, name)
    if not blob.exists() and not meta.exists():
        return state, None
    try:
        record = json.loads(meta.read_text())
        carried = flax.serialization.from_bytes(jax.device_get(_carried(state)), blob.read_bytes())
    except Exception as err:  # missing half of the pair, truncated, or a tree of another shape
        raise ValueError(f"{blob}: cannot resume expert training from it ({type(err).__name__}: {err}); "
                         f"delete {blob.name} and {meta.name} to start afresh") from err
    if record.get("fingerprint") != fingerprint:
        raise ValueError(f"{meta}: written for env fingerprint {record.get('fingerprint')}, this env has "
                         f"{fingerprint}; delete the pair or pass another --state-dir")
    if ppo is not None and "ppo" in record:
        ppo = json.loads(json.dumps(ppo))  # tuples as the record holds them
        diff = sorted(k for k in set(ppo) | set(record["ppo"]) if ppo.get(k) != record["ppo"].get(k))
        if diff:
            fields = ", ".join(f"{k}: {record['ppo'].get(k)!r} there, {ppo.get(k)!r} now" for k in diff)
            raise ValueError(f"{meta}: written with other PPO settings ({fields}); train with those, "
                             "or delete the pair or pass another --state-dir to start afresh")
    carried = dict(carried, key=jax.random.wrap_key_data(carried["key"]))
    return state.replace(**carried), record
