"""python -m guitar_jax.render: a run's learner beside the expert and pi* in one video, and what it refuses.

The run folder is made without training: pointmass's config and its shipped pi* saved as the
learner of seed 0, so the three panels are one policy acting from one start state.
"""

import json

import imageio.v3 as iio
import jax
import numpy as np
import pytest
from PIL import Image

from guitar_jax import compare, render
from guitar_jax.config import load_config
from guitar_jax.data import load_named_policy
from guitar_jax.envs import make_env
from guitar_jax.policy import save_learners

from cli_helpers import cli_error

LABEL_ROWS = 20  # the text label sits above this row; the scene is below


@pytest.fixture(scope="module")
def gl():
    """MuJoCo's renderer under render.py's MUJOCO_GL (egl unless set): skipped, naming why, without it."""
    try:
        render.check_gl()
    except render.RenderError as err:
        pytest.skip(f"no OpenGL backend for MuJoCo: {err}")


def make_run(folder, seeds: int = 1):
    """A run folder as guitar_jax.run writes one, its learners pointmass's pi*."""
    cfg = load_config("guitar", "pointmass", "cpu")
    folder.mkdir()
    (folder / "config.json").write_text(cfg.to_json())
    pi_star = load_named_policy(cfg.realizable_policy)
    params = jax.tree.map(lambda x: np.stack([np.asarray(x)] * seeds), pi_star.params)
    save_learners(folder, pi_star.network, params, {"env": cfg.env, "algo": cfg.algo, "seed": cfg.seed, "env_steps": 0})
    return cfg


@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")  # imageio reads the MP4 through an ffmpeg subprocess
def test_learner_expert_and_pi_star_side_by_side(gl, tmp_path, capsys):
    run = tmp_path / "run"
    make_run(run)
    out = tmp_path / "v.mp4"
    assert render.main([str(run), "--steps", "8", "--out", str(out)]) == 0
    assert f"video: {out}" in capsys.readouterr().out
    video = iio.imread(out, index=None)
    assert video.shape == (8, 240, 3 * 320, 3)
    panels = [p[:, LABEL_ROWS:].astype(np.int16) for p in np.split(video, 3, axis=2)]
    for panel in panels:  # each frame of each panel shows something: not one colour
        assert (panel.reshape(8, -1).max(1) - panel.reshape(8, -1).min(1) > 50).all()
    # One policy from one start state: the scenes agree up to the codec, and the point mass moves.
    assert np.abs(panels[0] - panels[2]).mean() < 1.0 and np.abs(panels[1] - panels[2]).mean() < 1.0
    assert np.abs(panels[0][0] - panels[0][-1]).max() > 50

    # GIF at other sizes, real time by default: the point mass's dt is 0.1 s, so 100 ms a frame.
    gif = tmp_path / "v.gif"
    assert render.main([str(run), "--steps", "8", "--width", "160", "--height", "120", "--out", str(gif)]) == 0
    assert iio.imread(gif, index=None).shape == (8, 120, 3 * 160, 3)
    with Image.open(gif) as image:
        assert image.info["duration"] == 100


def frames_of(env, label: str, qpos: np.ndarray) -> np.ndarray:
    """render.frames [T, 120, 160, 3] of one panel posed by hand at qpos [T, 1, nq] (no MJX rollout)."""
    steps = len(qpos)
    traj = {"qpos": qpos, "qvel": np.zeros((steps, 1, env.mj_model.nv)), "reward": np.zeros((steps, 1)),
            "done": np.zeros((steps, 1)), "goal": np.zeros(2)}
    return np.stack(list(render.frames(env, [render.Panel(label, None, None)], traj, 160, 120)))


def test_a_maze_from_above_shows_the_robot_in_orange_and_its_path_in_blue(gl):
    """frames() on a U-maze trajectory made by hand (no MJX rollout): the ant slides 3 m along the
    free corridor from its start; its path so far is drawn, the first frame has none."""
    env = make_env("antmaze_umaze")
    model, steps = env.mj_model, 6
    qpos = np.tile(model.qpos0, (steps, 1, 1))
    qpos[:, 0, 0] += np.linspace(0.0, 3.0, steps)
    video = frames_of(env, "ant", qpos)
    scene = video[:, LABEL_ROWS:].astype(np.int16)
    blue = ((scene[..., 2] > 170) & (scene[..., 0] < 90)).sum((1, 2))
    orange = ((scene[..., 0] > 170) & (scene[..., 2] < 90) & (scene[..., 0] - scene[..., 1] > 60)).sum((1, 2))
    assert blue[0] == 0 and blue[-1] > 8 and np.all(np.diff(blue) >= 0), blue  # the path grows
    assert np.all(orange > 3), orange  # the ant, a few pixels wide from above, stays in view
    assert not np.all(model.geom_rgba[model.geom_bodyid > 0] == render.BODY_RGBA, axis=1).any()  # the env's own model kept


def test_a_runner_past_the_models_floor_still_stands_on_a_checkered_floor(gl):
    """Brax's floor is drawn 40 m across; an expert humanoid runs past its edge within 300 steps.
    The video draws it 10x wider with the same squares: 30 m out, the ground below is checkered."""
    env = make_env("humanoid")
    model = env.mj_model
    qpos = np.tile(model.qpos0, (2, 1, 1))
    qpos[1, 0, 0] = 30.0
    video = frames_of(env, "humanoid", qpos)
    ground = video[:, -30:].astype(np.int16).mean(-1)  # the bottom rows: the floor at the runner's feet
    for frame in ground:
        assert (frame > 150).mean() > 0.2 and (frame < 60).mean() > 0.2, "no checkered floor"
    assert model.geom_size[0, 0] == 20.0  # the env's own model kept


def make_comparison(folder, labels=("guitar", "mm", "bc"), saved="guitar"):
    """A comparison folder of `labels` (algorithms or variants, as compare.configs_for builds them):
    comparison.json and the policies of `saved` only."""
    folder.mkdir()
    configs = {a: c.to_dict() for a, c in compare.configs_for(list(labels), "pointmass", "cpu", {}).items()}
    (folder / "comparison.json").write_text(json.dumps({"algos": list(configs), "not_applicable": {},
                                                        "configs": configs}))
    (folder / "config.json").write_text(load_config("guitar", "pointmass", "cpu").to_json())
    make_run(folder / saved)


@pytest.mark.filterwarnings("ignore:os.fork:RuntimeWarning")
def test_a_comparisons_variant_renders_under_its_own_name(gl, tmp_path):
    """--algo guitar@alpha=0.25 of a comparison folder reads that member's config and policies and
    writes RUN_DIR/guitar@alpha=0.25-video.mp4 by default, beside (not over) guitar's video."""
    run = tmp_path / "cmp"
    variant = "guitar@alpha=0.25"
    make_comparison(run, ("guitar", variant), saved=variant)
    cfg, folder, comparison = render.resolve_run(run, variant)
    assert (cfg.alpha, folder, comparison) == (0.25, run / variant, True)
    assert render.main([str(run), "--algo", variant, "--steps", "2"]) == 0
    assert (run / f"{variant}-video.mp4").is_file() and not (run / "guitar-video.mp4").exists()


@pytest.mark.parametrize("case, argv, expected", [
    ("empty", [], "{run}: no config.json or comparison.json there; pass a run folder written by python -m guitar_jax.run"),
    ("config only", [], "{run}: no policies/ folder"),
    ("one seed", ["--seed", "3"], "--seed 3: {run}/policies holds 1 seed(s); pass --seed 0"),
    ("comparison", ["--algo", "mm"], "--algo mm: {run} holds policies of guitar; pass one of those"),
    ("one seed", ["--algo", "mm"], "--algo mm: {run} is a run of guitar alone; --algo picks an algorithm of a comparison"),
    ("one seed", ["--out", "x.avi"], "--out x.avi: the video is written as MP4 or GIF"),
    ("one seed", ["--steps", "101"], "--steps 101: an episode has 100 steps here; pass 1 to 100"),
])
def test_bad_input_is_named_with_its_fix(tmp_path, capsys, case, argv, expected):
    """Exit code 2 and one error line that names the folder or option and what to pass; no traceback."""
    run = tmp_path / "run"
    if case == "empty":
        run.mkdir()
    elif case == "config only":
        run.mkdir()
        (run / "config.json").write_text(load_config("guitar", "pointmass", "cpu").to_json())
    elif case == "one seed":
        make_run(run)
    else:
        make_comparison(run)
    assert render.main([str(run), *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert cli_error(captured.err).startswith("error: " + expected.format(run=run))


def test_without_opengl_it_stops_before_the_rollout_naming_the_fix(tmp_path, capsys, monkeypatch):
    """No OpenGL backend: one error line with the fix, exit code 2, no video, and no MJX rollout
    compiled first (the check comes before it)."""
    run = tmp_path / "run"
    make_run(run)

    def no_gl(*args, **kwargs):
        raise RuntimeError("no display")

    def no_rollout(*args, **kwargs):
        raise AssertionError("the rollout ran before the OpenGL check")

    monkeypatch.setattr(render.mujoco, "Renderer", no_gl)
    monkeypatch.setattr(render, "rollout", no_rollout)
    assert render.main([str(run), "--out", str(tmp_path / "v.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: MuJoCo cannot render here") and "install EGL" in err, err
    assert not list(tmp_path.glob("*.mp4"))
