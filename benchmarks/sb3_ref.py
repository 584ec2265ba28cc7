"""The reference pipeline: stable-baselines3 SAC on gymnasium's native MuJoCo envs, env steps/s.

SB3 SAC with the paper's hyperparameters (configs/presets/paper.toml [sac]: buffer 1e6, batch
256, gamma 0.98, tau 0.02, train_freq 64, gradient_steps 64, lr 7.3e-4 linear, learning_starts
10,000) on paper.toml's `num_envs` = 1 env in a DummyVecEnv, so 64 transitions per 64 gradient
steps: update-to-data ratio 1 (results before 2026-12-23 used 16 envs x train_freq 4). Throughput is counted over
`timed_steps` env steps after learning_starts, from the second training call on (the first
builds torch's kernels), by a callback's clock. gSDE as paper.toml says (`use_sde`; Table 1: "gSDE on"), as our loop's
SAC in the comparison; SB3's Adam is not optimistic (ours is, ~10% slower on 2 cores). Needs the `bench` extra: pip install -e ".[bench]".

    python benchmarks/sb3_ref.py [--env Ant-v5] [--timed-steps 1024] [--threads N] [--json]

The suite's row 4 runs it in a child process (`measure_subprocess`), so that torch's threads and
SB3's replay buffer never share a process with the JAX loop it is compared against.
"""

import argparse
import importlib.util
import json
import subprocess
import sys
import time
from pathlib import Path

SKIP = "skipped: pip install -e .[bench]"
GYM_IDS = {"ant": "Ant-v5", "humanoid": "Humanoid-v5"}


def available() -> bool:
    """Whether the bench extra is installed (found, not imported: importing torch here would put
    its threads in the process that times our loop)."""
    return all(importlib.util.find_spec(m) is not None for m in ("gymnasium", "stable_baselines3", "torch"))


def fastest_threads(candidates=(1, 2), size: int = 256, reps: int = 200) -> tuple[int, dict]:
    """The torch thread count that runs [size]^3 matmuls fastest here, and the us per matmul of each.

    On the shared 2-core machine OpenMP with 2 threads can be 10x slower than 1 on SAC-sized
    matmuls (threads spin on a busy core), so SB3 gets whichever is faster right now.
    """
    import torch

    x, w = torch.randn(size, size), torch.randn(size, size)
    us = {}
    for n in candidates:
        torch.set_num_threads(n)
        for _ in range(10):
            x @ w
        t = time.perf_counter()
        for _ in range(reps):
            x @ w
        us[n] = (time.perf_counter() - t) / reps * 1e6
    return min(us, key=us.get), us


def paper_sac():
    """The [sac] table of configs/presets/paper.toml, as load_config layers it."""
    from guitar_jax.config import load_config

    cfg = load_config("guitar", env="ant", preset="paper")
    return cfg.sac, cfg.num_envs


def measure(gym_id: str, timed_steps: int, threads: int | None = None, seed: int = 0,
            learning_starts: int | None = None) -> dict:
    """SB3 SAC env steps/s after learning_starts; threads=None picks the fastest (fastest_threads)."""
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    probe = None
    if threads is None:
        threads, probe = fastest_threads()
    torch.set_num_threads(threads)
    sac, num_envs = paper_sac()
    starts = sac.learning_starts if learning_starts is None else learning_starts
    per_call = sac.train_freq * num_envs
    cycles = max(1, -(-timed_steps // per_call))
    total = starts + per_call * (cycles + 3)  # the first training call is a warm-up
    venv = make_vec_env(gym_id, n_envs=num_envs, seed=seed, vec_env_cls=DummyVecEnv)
    lr0 = sac.learning_rate
    lr = (lambda progress: lr0 * progress) if sac.lr_schedule == "linear" else lr0
    model = SAC("MlpPolicy", venv, buffer_size=sac.buffer_size, batch_size=sac.batch_size, gamma=sac.gamma,
                tau=sac.tau, train_freq=sac.train_freq, gradient_steps=sac.grad_steps, learning_rate=lr,
                learning_starts=starts, policy_kwargs={"net_arch": list(sac.hidden)}, use_sde=sac.gsde,
                device="cpu", seed=seed,
                verbose=0)

    class Clock(BaseCallback):
        def __init__(self):
            super().__init__()
            self.marks = []

        def _on_step(self) -> bool:
            self.marks.append((self.num_timesteps, time.perf_counter()))
            return True

    clock = Clock()
    t0 = time.perf_counter()
    model.learn(total_timesteps=total, callback=clock)
    wall = time.perf_counter() - t0
    # Marks are taken after each vec-env step and training runs after every train_freq-th, so
    # between two marks that open a rollout (list index a multiple of train_freq) lie whole
    # (collect, train) cycles. The window opens after the first training call.
    tf = sac.train_freq
    opens = [m for i, m in enumerate(clock.marks) if i % tf == 0]
    first = next(m for m in opens if m[0] > starts + per_call)
    last = opens[-1]
    steps = last[0] - first[0]
    seconds = last[1] - first[1]
    prefill = next(m for m in clock.marks if m[0] >= starts)
    return {"gym_id": gym_id, "num_envs": num_envs, "train_freq": sac.train_freq, "grad_steps": sac.grad_steps,
            "utd": sac.grad_steps / per_call, "use_sde": bool(sac.gsde), "learning_starts": starts, "timed_env_steps": steps,
            "env_steps_per_s": steps / seconds, "grad_steps_per_s": steps * sac.grad_steps / per_call / seconds,
            "random_phase_env_steps_per_s": prefill[0] / (prefill[1] - t0),
            "obs_size": int(venv.observation_space.shape[0]), "wall_s": wall, "torch": torch.__version__,
            "torch_threads": threads, "torch_matmul_us_by_threads": probe}


def measure_subprocess(gym_id: str, timed_steps: int, learning_starts: int | None = None) -> dict:
    """`measure` in a child Python process; its result comes back as the child's last stdout line."""
    cmd = [sys.executable, "-m", "benchmarks.sb3_ref", "--env", gym_id, "--timed-steps", str(timed_steps), "--json"]
    if learning_starts is not None:
        cmd += ["--learning-starts", str(learning_starts)]
    root = Path(__file__).resolve().parent.parent  # where `-m benchmarks.sb3_ref` resolves, whatever the cwd
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=root)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="Ant-v5")
    p.add_argument("--timed-steps", type=int, default=1024)
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: the faster of 1 and 2)")
    p.add_argument("--learning-starts", type=int, default=None, help="default: paper.toml's")
    p.add_argument("--json", action="store_true", help="print the result as one JSON line")
    args = p.parse_args(argv)
    if not available():
        print(SKIP)
        return
    row = measure(args.env, args.timed_steps, args.threads, learning_starts=args.learning_starts)
    print(json.dumps(row) if args.json else row)


if __name__ == "__main__":
    main()
