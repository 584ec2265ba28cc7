"""One command per figure of the paper: `python -m guitar_jax.experiments NAME [--out results]`.

A figure (configs/experiments/NAME.toml) is settings x algorithms x seeds at one preset. Each
setting is one comparison run (guitar_jax/compare.py: the IRL algorithms in one program, the BC
baselines beside it) in OUT/NAME/SETTING/; the figure's table, OUT/NAME/summary.md, gathers them.
A setting already finished is kept; one stopped (--time-budget, a kill) is resumed; so the same
command, run again, goes on where the last call stopped. A finished setting gets a video of GUITAR's
learner (seed 0) beside the expert and pi*, OUT/NAME/SETTING/guitar-video.mp4 (guitar_jax/render.py;
--no-video to skip it; without OpenGL the figure is written and the video left out, with a warning).

    python -m guitar_jax.experiments --list
    python -m guitar_jax.experiments dynamics --time-budget 540     # stops, and resumes on the next call
"""

import argparse
import dataclasses
import json
import logging
import sys
import time
import tomllib
from pathlib import Path

from guitar_jax.config import ConfigError
from guitar_jax.paths import data_dir

log = logging.getLogger("guitar_jax.run")
KEYS = {"description", "settings", "algos", "preset", "seeds", "set", "departure"}


@dataclasses.dataclass(frozen=True)
class Figure:
    """A figure's runs: `settings` x `algos` x `seeds` at `preset`, with `set` overrides for all."""

    name: str
    description: str
    settings: tuple
    algos: tuple
    preset: str
    seeds: int
    set: dict
    departure: str | None = None


def names() -> list[str]:
    return sorted(p.stem for p in (data_dir("configs") / "experiments").glob("*.toml"))


def load(name: str) -> Figure:
    """configs/experiments/<name>.toml as a Figure; ConfigError naming the file and the fix."""
    path = data_dir("configs") / "experiments" / f"{name}.toml"
    if not path.is_file():
        raise ConfigError(f"no experiment {name!r}: the experiments are {', '.join(names())} "
                          f"(configs/experiments/*.toml; python -m guitar_jax.experiments --list)")
    table = tomllib.loads(path.read_text())
    unknown = set(table) - KEYS
    missing = {"description", "settings", "algos", "preset", "seeds"} - set(table)
    if unknown or missing:
        raise ConfigError(f"{path}: {'unknown keys ' + ', '.join(sorted(unknown)) if unknown else ''}"
                          f"{'; ' if unknown and missing else ''}{'missing ' + ', '.join(sorted(missing)) if missing else ''}"
                          f"; the keys are {', '.join(sorted(KEYS))}")
    return Figure(name=name, description=table["description"], settings=tuple(table["settings"]),
                  algos=tuple(table["algos"]), preset=table["preset"], seeds=int(table["seeds"]),
                  set=dict(table.get("set", {})), departure=table.get("departure"))


def configs(figure: Figure, setting: str, extra: dict | None = None) -> dict:
    """{algo: Config} of one setting of the figure (compare.configs_for: one program's members)."""
    from guitar_jax import compare

    return compare.configs_for(list(figure.algos), setting, figure.preset,
                               {"seeds": figure.seeds, **figure.set, **(extra or {})})


def _state(folder: Path) -> str:
    """"new", "stopped" (a comparison begun) or "finished"."""
    summary = folder / "summary.json"
    if summary.is_file() and json.loads(summary.read_text()).get("finished"):
        return "finished"
    return "stopped" if (folder / "comparison.json").is_file() else "new"


def video(folder: Path, steps: int | None = None) -> Path | None:
    """The setting's video (render.render: GUITAR's learner, else the first saved) unless one is there."""
    from guitar_jax import render

    done = sorted(folder.glob("*-video.mp4"))
    if done:
        return done[0]
    try:
        path = render.render(folder, steps=steps)
    except render.RenderError as err:  # the numbers are written; only the picture is missing
        log.warning("%s: no video, MuJoCo's renderer found no OpenGL (%s); set MUJOCO_GL=egl or osmesa "
                    "and run `python -m guitar_jax.render %s`", folder, err, folder)
        return None
    except ConfigError as err:  # a setting of BC baselines only: no learner policy saved
        log.info("%s: no video (%s)", folder, err)
        return None
    log.info("video: %s", path)
    return path


def run(figure: Figure, out: Path, *, time_budget: float | None = None, extra: dict | None = None,
        progress: bool = True, video_steps: int | None = None, videos: bool = True) -> dict:
    """Runs (or resumes) every setting of `figure` under out/<name>/; returns {setting: summary or state}.

    Each finished setting gets its video (`video`, `video_steps` frames) unless videos=False."""
    from guitar_jax import compare
    from guitar_jax.run import create_folder

    t0, root, results, ran = time.time(), Path(out) / figure.name, {}, False
    root.mkdir(parents=True, exist_ok=True)
    for setting in figure.settings:
        folder = root / setting
        state = _state(folder)
        # As run.py's budget, a call makes progress: its first setting runs at least one evaluation period.
        left = None if time_budget is None else max(time_budget - (time.time() - t0), 1e-9)
        if state == "finished":
            log.info("%s: %s is finished (%s); kept", figure.name, setting, folder)
        elif ran and left is not None and time.time() - t0 >= time_budget:
            log.info("%s: no time left for %s; run the command again to go on", figure.name, setting)
            results[setting] = "not started" if state == "new" else "stopped"
            continue
        else:
            if state == "new":
                cfgs = configs(figure, setting, extra)
                compare.write_comparison(create_folder(folder), cfgs)
            else:
                cfgs = compare.load_comparison(folder)
            log.info("%s: %s %s (%s)", figure.name, "resuming" if state == "stopped" else "running", setting, folder)
            compare.train(cfgs, folder, time_budget=left, progress=progress)
            ran = True
        results[setting] = json.loads((folder / "summary.json").read_text())
        if videos and results[setting].get("finished"):
            video(folder, video_steps)
    (root / "summary.md").write_text(figure_table(figure, results, extra))
    return results


def figure_table(figure: Figure, results: dict, extra: dict | None = None) -> str:
    """summary.md of a figure: each setting's table (compare.summary_table), in the figure's order."""
    from guitar_jax import compare

    command = f"python -m guitar_jax.experiments {figure.name}"
    lines = [f"# {figure.name}: {figure.description}", "",
             f"`{command}` (configs/experiments/{figure.name}.toml): {figure.preset} preset, {figure.seeds} seeds, "
             f"algorithms {', '.join(figure.algos)}." + (f" Departure from the paper: {figure.departure}."
                                                          if figure.departure else "")
             + (f" Overridden for this table (--set): {extra}." if extra else ""), ""]
    for setting in figure.settings:
        result = results.get(setting)
        if isinstance(result, dict):
            lines.append(compare.summary_table(result).replace("# ", "## ", 1))
        else:
            lines += [f"## {setting}", "", f"{result or 'not run'}: run `{command}` again to go on.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    from guitar_jax.run import show_stages, prefer_eigen_dots

    prefer_eigen_dots()  # as the main job: before any JAX computation (guitar_jax/_xla_flags.py)
    p = argparse.ArgumentParser(prog="python -m guitar_jax.experiments", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("name", nargs="?", help="the figure: a file of configs/experiments/ without .toml")
    p.add_argument("--list", action="store_true", help="list the figures and what each runs")
    p.add_argument("--out", type=Path, default=Path("results"), help="figures go to OUT/NAME/ (default results/)")
    p.add_argument("--time-budget", type=float, default=None,
                   help="seconds for this call: the run in progress stops with a checkpoint; run again to resume")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key for every setting (a departure: say so where you publish it)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--no-video", action="store_true", help="no video of each finished setting's learner")
    args = p.parse_args(argv)
    show_stages()  # the main job's stage lines on stderr (an import's logging.warning set the root logger to WARNING)
    try:
        if args.list or not args.name:
            for name in names():
                f = load(name)
                print(f"{name:14s} {f.description}: {', '.join(f.settings)}; {f.preset} preset, {f.seeds} seeds")
            return 0 if args.list else 2
        from guitar_jax.config import parse_sets

        figure = load(args.name)
        results = run(figure, args.out, time_budget=args.time_budget, extra=parse_sets(args.set),
                      progress=not args.no_progress, videos=not args.no_video)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    done = sum(isinstance(r, dict) and r.get("finished") for r in results.values())
    print(f"{figure.name}: {done} of {len(figure.settings)} settings finished; table: "
          f"{Path(args.out) / figure.name / 'summary.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
