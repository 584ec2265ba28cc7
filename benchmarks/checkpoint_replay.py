"""What a checkpoint of a SAC replay costs per evaluation period: incremental segments against the whole buffer.

A paper-preset learner on humanoid_long_thigh holds a 1M-row replay (obs 270, action 17: 2.2 GB
in float32) and, at 50k env steps per evaluation period, adds 50k rows between two checkpoints.
`checkpoint.save` now writes those rows only (guitar_jax/checkpoint.py); before, every save wrote
the whole buffer. This script fills a buffer of that shape, then times, in one process:
  - the first save (every row so far: a full buffer's worth once the ring is full),
  - later saves after `--rows` new rows each (the incremental segments),
  - a save of the same state with the replay packed whole into orbax (the former behaviour),
and a restore. Bytes on disk are reported beside the times.

    python benchmarks/checkpoint_replay.py [--capacity 1000000] [--rows 50000] [--saves 3]
"""

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax import checkpoint
from guitar_jax.agents import replay
from guitar_jax.types import Transition

try:
    from benchmarks.common import write_result
except ImportError:  # run as a script
    from common import write_result


def rows(start: int, n: int, obs: int, act: int) -> Transition:
    v = jnp.arange(start, start + n, dtype=jnp.float32)[:, None]
    return Transition(obs=jnp.broadcast_to(v, (n, obs)), action=jnp.broadcast_to(v, (n, act)), reward=v[:, 0],
                      discount=v[:, 0], next_obs=jnp.broadcast_to(v + 0.5, (n, obs)), truncation=v[:, 0])


def disk_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in Path(path).rglob("*") if p.is_file())


def fill(buffer, start: int, n: int, obs: int, act: int, chunk: int = 50_000):
    # An empty buffer's zero leaves may share one device buffer: its first insert is not donated.
    insert, donating = jax.jit(replay.insert), jax.jit(replay.insert, donate_argnums=0)
    for k in range(0, n, chunk):
        buffer = (donating if k else insert)(buffer, rows(start + k, min(chunk, n - k), obs, act))
    return buffer


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--capacity", type=int, default=1_000_000)
    p.add_argument("--rows", type=int, default=50_000, help="rows added between two saves (one evaluation period)")
    p.add_argument("--saves", type=int, default=3)
    p.add_argument("--obs", type=int, default=270)
    p.add_argument("--act", type=int, default=17)
    args = p.parse_args()
    root = Path(tempfile.mkdtemp(prefix="ckpt_replay_"))
    try:
        state = {"replay": fill(replay.init(args.capacity, args.obs, args.act), 0, args.capacity, args.obs, args.act)}
        out = {"capacity": args.capacity, "rows_per_period": args.rows, "obs": args.obs, "act": args.act,
               "buffer_gb": args.capacity * (2 * args.obs + args.act + 3) * 4 / 1e9, "incremental": []}
        t0 = time.perf_counter()
        checkpoint.save(root / "inc", 1, state)
        out["first_save_s"], out["first_save_gb"] = time.perf_counter() - t0, disk_bytes(root / "inc") / 1e9
        for i in range(args.saves):
            state = {"replay": fill(state["replay"], 10 ** 7 * (i + 1), args.rows, args.obs, args.act)}
            jax.block_until_ready(state)
            before = disk_bytes(root / "inc")
            t0 = time.perf_counter()
            checkpoint.save(root / "inc", i + 2, state)
            out["incremental"].append({"save_s": time.perf_counter() - t0,
                                       "written_gb": (disk_bytes(root / "inc") - before) / 1e9})
        t0 = time.perf_counter()
        restored = checkpoint.restore(checkpoint.latest(root / "inc"), state)
        out["restore_s"] = time.perf_counter() - t0
        same = all(np.array_equal(np.asarray(a), np.asarray(b)) for a, b in
                   zip(jax.tree.leaves(restored), jax.tree.leaves(state)))
        out["restore_equal"] = bool(same)
        # The former behaviour: the buffer as plain arrays (no ring_checkpoint class), packed whole.
        whole = {"replay": dict(data=state["replay"].data, pos=state["replay"].pos, size=state["replay"].size)}
        t0 = time.perf_counter()
        checkpoint.save(root / "whole", 1, whole)
        out["whole_save_s"], out["whole_save_gb"] = time.perf_counter() - t0, disk_bytes(root / "whole") / 1e9
    finally:
        shutil.rmtree(root, ignore_errors=True)
    inc = ", ".join(f"{r['save_s']:.2f} s ({r['written_gb']:.2f} GB)" for r in out["incremental"])
    print(f"replay {args.capacity:,} rows ({out['buffer_gb']:.2f} GB): whole-buffer save {out['whole_save_s']:.1f} s "
          f"({out['whole_save_gb']:.2f} GB); incremental saves of {args.rows:,} new rows {inc}; first save "
          f"{out['first_save_s']:.1f} s; restore {out['restore_s']:.1f} s, equal: {out['restore_equal']}", flush=True)
    print(write_result("checkpoint_replay", out))


if __name__ == "__main__":
    main()
