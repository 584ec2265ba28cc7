"""A video of a run's learner beside the expert and pi*: `python -m guitar_jax.render RUN_DIR`.

    python -m guitar_jax.render runs/2026-12-24-ant_long_legs-guitar-s0           # -> video.mp4 there
    python -m guitar_jax.render runs/2026-12-24-ant_long_legs-compare-s0 --algo mm --seed 2 --out mm.gif

The learner (RUN_DIR/policies/seed<i>.msgpack, saved at the run's last evaluation), the expert and
pi* (the config's expert_policy and realizable_policy) act deterministically, tanh(mean), from one
start state of the learner's env, so the panels show what each does on the learner's body or
maze. A panel whose episode has ended (a fall, a maze's goal) holds its last frame. A maze is seen
from above, the robot drawn in orange and its torso's path so far in blue. The floor is drawn 10x
wider than the model's (a runner leaves Brax's 40 m floor within a few hundred steps).
"""

import argparse
import copy
import dataclasses
import functools
import importlib
import json
import os
import sys
import warnings
from pathlib import Path

import imageio.v2 as imageio
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from PIL import Image, ImageDraw

from guitar_jax.config import Config, ConfigError, config_from_dict
from guitar_jax.envs import make_env
from guitar_jax.envs.build import wall_geoms
from guitar_jax.experiment import reference_policies
from guitar_jax.policy import load_policy
from guitar_jax.run import _enable_compile_cache

FORMATS = (".mp4", ".gif")


class RenderError(RuntimeError):
    """MuJoCo's renderer found no OpenGL context."""


@dataclasses.dataclass(frozen=True)
class Panel:
    """One policy of the video: its label, network and params."""

    label: str
    network: object
    params: object


def _read_json(path: Path) -> dict:
    try:
        raw = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path} is not valid JSON ({err}); the run folder is damaged") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path} holds a JSON {type(raw).__name__}, not an object; the run folder is damaged")
    return raw


def resolve_run(run_dir: Path, algo: str | None) -> tuple[Config, Path, bool]:
    """(the learner's config, the folder of its policies/, whether run_dir is a comparison)."""
    if (run_dir / "comparison.json").is_file():  # before config.json: a comparison folder has both
        configs = _read_json(run_dir / "comparison.json").get("configs", {})
        saved = [a for a in configs if (run_dir / a / "policies").is_dir()]
        if algo is None:
            if not saved:
                raise ConfigError(f"{run_dir}: no algorithm of this comparison has saved policies (ALGO/policies/); "
                                  "the IRL algorithms save theirs at each evaluation, BC saves none")
            algo = "guitar" if "guitar" in saved else saved[0]
        if algo not in saved:
            raise ConfigError(f"--algo {algo}: {run_dir} holds policies of {', '.join(saved) or 'no algorithm'}; "
                              f"pass one of those")
        cfg = config_from_dict(configs[algo], source=f"{run_dir}/comparison.json")
        return cfg, run_dir / algo, True
    if not (run_dir / "config.json").is_file():
        raise ConfigError(f"{run_dir}: no config.json or comparison.json there; pass a run folder written by "
                          "python -m guitar_jax.run (the one it prints as 'run folder: ...')")
    cfg = config_from_dict(_read_json(run_dir / "config.json"), source=f"{run_dir}/config.json")
    if algo is not None and algo != cfg.algo:
        raise ConfigError(f"--algo {algo}: {run_dir} is a run of {cfg.algo} alone; --algo picks an algorithm of a "
                          "comparison folder, drop it")
    return cfg, run_dir, False


def learner_file(folder: Path, seed: int) -> Path:
    """folder/policies/seed<seed>.msgpack; errors name the seeds there."""
    count = len(list((folder / "policies").glob("seed*.msgpack")))
    if not count:
        raise ConfigError(f"{folder}: no policies/ folder (or no seed*.msgpack in it); a run saves its learners "
                          "there at each evaluation, so render a run that has passed its first evaluation (BC runs "
                          "save none)")
    path = folder / "policies" / f"seed{seed}.msgpack"
    if not path.is_file():
        raise ConfigError(f"--seed {seed}: {folder / 'policies'} holds {count} seed(s); pass --seed 0"
                          f"{f' to {count - 1}' if count > 1 else ''}")
    return path


def panels(cfg: Config, env, path: Path, seed: int, name: str | None = None) -> list[Panel]:
    """The learner (labelled `name`, default cfg.algo), then the expert and pi* of cfg that can act
    on env (a missing one is noted)."""
    network, params, _ = load_policy(path)
    if (network.obs_size, network.action_size) != (env.observation_size, env.action_size):
        raise ConfigError(f"{path}: a policy of {network.obs_size} observations and {network.action_size} actions, "
                          f"but {env.name} has {env.observation_size} and {env.action_size}; the file is not this "
                          "run's learner")
    out = [Panel(f"{name or cfg.algo} seed {seed}", network, params)]
    found = {label: (name, net, p) for label, name, net, p in reference_policies(cfg, env)}
    for label, name in (("expert", cfg.expert_policy), ("pi*", cfg.realizable_policy)):
        if label in found:
            out.append(Panel(f"{label} ({name})", *found[label][1:]))
        else:
            print(f"note: no {label} panel: policy {name or '(none named)'} is not shipped or acts on another "
                  f"observation size than {env.name}'s", file=sys.stderr)
    return out


@functools.lru_cache(maxsize=8)
def _rollout_fn(env, networks: tuple, steps: int):
    """One program for every panel (one MJX compile): the panels' envs are one vmapped batch."""

    def run(params, key):
        start = env.reset(key)
        state = jax.tree.map(lambda x: jnp.stack([x] * len(networks)), start)

        def body(state, _):
            action = jnp.stack([n.mode(p, o) for n, p, o in zip(networks, params, state.obs)])
            state = jax.vmap(env.step)(state, action)
            return state, (state.pipeline_state.qpos, state.pipeline_state.qvel, state.reward, state.done)

        _, (qpos, qvel, reward, done) = jax.lax.scan(body, state, None, length=steps)
        return {"qpos": qpos, "qvel": qvel, "reward": reward, "done": done, "goal": start.info["goal"]}

    return jax.jit(run)


def rollout(env, shown: list[Panel], steps: int, key) -> dict:
    """qpos [T, P, nq], qvel [T, P, nv], reward and done [T, P] after each of T = steps env steps of
    the P panels from the start state env.reset(key), and that episode's goal, on the host."""
    run = _rollout_fn(env, tuple(p.network for p in shown), steps)
    return jax.device_get(run(tuple(p.params for p in shown), key))


def hold_after_end(done: np.ndarray, reward: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(step shown [T, P], running return [T, P], ended [T, P]): once an episode has ended a panel
    holds its last step. A NaN done (diverged physics) ends it too, as in evaluate.py."""
    t = np.arange(len(done))[:, None]
    ends = done != 0
    last = np.where(ends.any(0), ends.argmax(0), len(done) - 1)
    returns = np.cumsum(np.where(t <= last, reward, 0.0), axis=0)
    return np.minimum(t, last), returns, t > last


def top_down(model: mujoco.MjModel, walls: np.ndarray, aspect: float) -> mujoco.MjvCamera:
    """A fixed camera straight above the maze (+x right, +y up), its walls all in view."""
    lo = (model.geom_pos[walls] - model.geom_size[walls]).min(0)
    hi = (model.geom_pos[walls] + model.geom_size[walls]).max(0)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, 0.0]
    cam.azimuth, cam.elevation = 90.0, -90.0
    half_fov = np.deg2rad(model.vis.global_.fovy) / 2  # fovy is the vertical angle
    cam.distance = 0.52 * max(hi[1] - lo[1], (hi[0] - lo[0]) / aspect) / np.tan(half_fov) + hi[2]
    return cam


def camera_for(model: mujoco.MjModel, aspect: float):
    """data -> the camera of that frame: the maze from above, else the model's tracking camera,
    else a free camera on the root body."""
    walls = wall_geoms(model)
    if walls.size:
        cam = top_down(model, walls, aspect)
        return lambda data: cam
    if "track" in [model.camera(i).name for i in range(model.ncam)]:
        return lambda data: "track"
    cam = mujoco.MjvCamera()
    mujoco.mjv_defaultFreeCamera(model, cam)
    cam.distance = max(cam.distance, 3.0)  # the point mass's extent is 0.1 m: keep its target in view

    def follow(data):
        cam.lookat[:] = data.xpos[1]
        return cam

    return follow


def headless_gl() -> None:
    """EGL where the user chose no GL backend. `import guitar_jax` has imported mujoco already,
    which picked its backend then (glfw, which needs a display): that choice is made again."""
    if not os.environ.get("MUJOCO_GL"):
        from mujoco.rendering.classic import gl_context

        os.environ["MUJOCO_GL"] = "egl"
        importlib.reload(gl_context)


def make_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    headless_gl()
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as err:  # the GL backends fail in their own ways (ImportError, FatalError, EGL errors)
        raise RenderError(f"MuJoCo cannot render here (MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}; "
                          f"{type(err).__name__}: {err}); install EGL (apt-get install libegl1) or OSMesa "
                          "(libosmesa6, then MUJOCO_GL=osmesa), or set MUJOCO_GL to a backend this machine has") from err


def check_gl() -> None:
    """RenderError (naming the fix) where MuJoCo's renderer finds no OpenGL here; a 16-pixel probe."""
    make_renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()


def add_goal(scene: mujoco.MjvScene, goal: np.ndarray) -> None:
    """A green marker at the episode's (x, y) goal, for tasks whose model draws none (the point mass)."""
    if scene.ngeom < scene.maxgeom:
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.05, 0, 0]),
                            np.array([goal[0], goal[1], 0.0]), np.eye(3).ravel(), np.array([0.2, 0.8, 0.2, 0.8]))
        scene.ngeom += 1


FLOOR_SCALE = 10.0
TRAIL_RGBA = np.array([0.1, 0.55, 1.0, 1.0])  # the torso's path so far: blue on the grey floor
BODY_RGBA = np.array([0.95, 0.35, 0.1, 1.0])   # the robot in orange: seen from above it is a few pixels


def root_xy(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray | None:
    """[..., 2] the root body's (x, y) from qpos [..., nq] where it hangs on a free joint, else None."""
    if model.njnt == 0 or model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
        return None
    return qpos[..., model.jnt_qposadr[0]:model.jnt_qposadr[0] + 2]


def add_trail(scene: mujoco.MjvScene, xy: np.ndarray, every: int = 2) -> None:
    """Capsules along the path xy [n, 2] (every `every`-th point), just above the floor."""
    points = np.concatenate([xy[::every], xy[-1:]]) if len(xy) > 1 else xy
    for a, b in zip(points[:-1], points[1:]):
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), TRAIL_RGBA)
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.12, np.array([a[0], a[1], 0.05]),
                             np.array([b[0], b[1], 0.05]))
        scene.ngeom += 1


def label(pixels: np.ndarray, text: str) -> np.ndarray:
    """pixels [H, W, 3] with text in white on black at the top left."""
    image = Image.fromarray(pixels)
    draw = ImageDraw.Draw(image)
    box = draw.textbbox((4, 4), text)
    draw.rectangle((box[0] - 2, box[1] - 2, box[2] + 2, box[3] + 2), fill=(0, 0, 0))
    draw.text((4, 4), text, fill=(255, 255, 255))
    return np.asarray(image)


def frames(env, shown: list[Panel], traj: dict, width: int, height: int):
    """Yields the video's frames [height, P * width, 3], one per env step, the panels side by side."""
    model = copy.copy(env.mj_model)  # the env's model is shared: the framebuffer size is set on a copy
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    # The model's looks are set before the renderer: its GL context keeps the floor it first saw.
    # A runner leaves Brax's 40 x 40 m floor within a few hundred steps: draw it 10x wider, squares kept.
    planes = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    model.geom_size[planes, :2] *= FLOOR_SCALE
    materials = model.geom_matid[planes][model.geom_matid[planes] >= 0]
    model.mat_texrepeat[np.unique(materials)] *= FLOOR_SCALE
    # A maze is seen from above, the ant a few pixels wide: colour it, and draw where it has been.
    trail = root_xy(model, traj["qpos"]) if wall_geoms(model).size else None
    if trail is not None:
        body = model.geom_bodyid > 0
        model.geom_rgba[body], model.geom_matid[body] = BODY_RGBA, -1  # rgba is drawn only without a material
    data = mujoco.MjData(model)
    renderer = make_renderer(model, width, height)
    # Shadows and reflections cost 85% of a frame under software GL (Mesa's llvmpipe, 2 cores: 129 ms -> 20).
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
    camera = camera_for(model, width / height)
    marker = env.goal_size == 2 and "goal" not in [model.site(i).name for i in range(model.nsite)]
    step, returns, ended = hold_after_end(traj["done"], traj["reward"])
    try:
        for t in range(len(step)):
            row = []
            for p, panel in enumerate(shown):
                data.qpos[:], data.qvel[:] = traj["qpos"][step[t, p], p], traj["qvel"][step[t, p], p]
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera(data))
                if marker:
                    add_goal(renderer.scene, traj["goal"])
                if trail is not None:
                    add_trail(renderer.scene, trail[:step[t, p] + 1, p])
                text = f"{panel.label}  return {returns[t, p]:.1f}{'  (ended)' if ended[t, p] else ''}"
                row.append(label(renderer.render(), text))
            yield np.concatenate(row, axis=1)
    finally:
        renderer.close()


def write_video(out: Path, video, fps: float) -> None:
    """MP4 (H.264 through imageio-ffmpeg) or GIF (pillow), written beside out and then moved there."""
    partial = out.with_name(out.stem + ".partial" + out.suffix)
    with warnings.catch_warnings():
        # ffmpeg is a subprocess, forked and exec'd at once: JAX's warning about fork does not apply.
        warnings.filterwarnings("ignore", message=r"os\.fork\(\) was called", category=RuntimeWarning)
        if out.suffix.lower() == ".gif":
            writer = imageio.get_writer(partial, mode="I", duration=1000.0 / fps, loop=0)  # ms per frame
        else:  # sizes are even (checked), so ffmpeg needs no resize to its macro blocks
            writer = imageio.get_writer(partial, fps=fps, codec="libx264", macro_block_size=1)
        try:
            for frame in video:
                writer.append_data(frame)
        except BaseException:  # no half-written video is left behind
            writer.close()
            partial.unlink(missing_ok=True)
            raise
        writer.close()
    partial.replace(out)


def check_options(out: Path, steps: int, horizon: int, width: int, height: int, fps: float) -> None:
    if out.suffix.lower() not in FORMATS:
        raise ConfigError(f"--out {out}: the video is written as MP4 or GIF; give a name ending in .mp4 or .gif")
    if not 1 <= steps <= horizon:
        raise ConfigError(f"--steps {steps}: an episode has {horizon} steps here; pass 1 to {horizon}")
    if width < 16 or height < 16:
        raise ConfigError(f"--width {width} --height {height}: pass at least 16 pixels each")
    if out.suffix.lower() == ".mp4" and (width % 2 or height % 2):
        raise ConfigError(f"--width {width} --height {height}: H.264 (MP4) needs even sizes; pass even ones")
    if not fps > 0:
        raise ConfigError(f"--fps {fps}: pass a positive number of frames per second")


def render(run_dir: Path, out: Path | None = None, algo: str | None = None, seed: int = 0, steps: int | None = None,
           width: int = 320, height: int = 240, fps: float | None = None) -> Path:
    """Writes the video of run_dir's learner `seed` beside the expert and pi*; returns its path."""
    run_dir = Path(run_dir)
    cfg, folder, comparison = resolve_run(run_dir, algo)
    path = learner_file(folder, seed)
    env = make_env(cfg.env)
    name = folder.name if comparison else cfg.algo  # a comparison's label: an algorithm or its variant
    out = Path(out) if out is not None else run_dir / (f"{name}-video.mp4" if comparison else "video.mp4")
    steps = min(500, env.episode_length) if steps is None else steps
    fps = 1.0 / env.dt if fps is None else fps  # real time
    check_options(out, steps, env.episode_length, width, height, fps)
    shown = panels(cfg, env, path, seed, name)
    check_gl()  # no OpenGL: say so before the rollout's compile
    _enable_compile_cache()  # an MJX rollout compiles for 15-60 s on a CPU: a second video skips it
    traj = rollout(env, shown, steps, jax.random.key(cfg.seed))
    write_video(out, frames(env, shown, traj, width, height), fps)
    return out


def parse_args(argv):
    p = argparse.ArgumentParser(prog="python -m guitar_jax.render", description="Writes a video of a run's "
                                "learner beside the expert and pi*, all three on the learner's env.")
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run folder of python -m guitar_jax.run")
    p.add_argument("--algo", help="the algorithm of a comparison folder (default: guitar, else the first saved)")
    p.add_argument("--seed", type=int, default=0, help="the learner's seed index (default 0)")
    p.add_argument("--steps", type=int, help="frames, one per env step (default: 500 or the episode length)")
    p.add_argument("--width", type=int, default=320, help="pixels per panel (default 320)")
    p.add_argument("--height", type=int, default=240, help="pixels (default 240)")
    p.add_argument("--fps", type=float, help="frames per second (default: real time, 1 / the env's dt)")
    p.add_argument("--out", type=Path, help="an .mp4 or .gif (default: RUN_DIR/video.mp4, RUN_DIR/ALGO-video.mp4 "
                                            "for a comparison)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        out = render(args.run_dir, args.out, args.algo, args.seed, args.steps, args.width, args.height, args.fps)
    except (ConfigError, RenderError, OSError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"video: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
