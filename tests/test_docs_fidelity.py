"""docs/paper-fidelity.md cannot rot silently: its file:line links, `--set` keys and tables stay valid."""

import re
from pathlib import Path

from guitar_jax.config import valid_keys

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "paper-fidelity.md"
# `path:12` or `path:12-18`, the path from the repository root.
LINK = re.compile(r"`([\w./-]+\.(?:py|toml|md|xml|json|txt)):(\d+)(?:-(\d+))?`")
SET_KEY = re.compile(r"--set ([\w.]+)=")


def links(text: str) -> list[tuple[str, int, int]]:
    return [(path, int(lo), int(hi or lo)) for path, lo, hi in LINK.findall(text)]


def test_every_file_line_link_points_into_an_existing_file():
    text = DOC.read_text()
    found = links(text)
    assert len(found) > 100, f"only {len(found)} file:line links parsed; did the link format change?"
    broken = []
    for path, lo, hi in found:
        file = ROOT / path
        if not file.is_file():
            broken.append(f"{path}:{lo} (no such file)")
            continue
        lines = len(file.read_text().splitlines())
        if not 1 <= lo <= hi <= lines:
            broken.append(f"{path}:{lo}-{hi} (the file has {lines} lines)")
    assert broken == [], "stale links in docs/paper-fidelity.md: " + "; ".join(broken)


def test_link_parser_reads_single_lines_and_ranges():
    assert links("see `configs/base.toml:4` and `envs/ant.toml:6-7`, not configs/base.toml:4") == [
        ("configs/base.toml", 4, 4), ("envs/ant.toml", 6, 7)]


def test_every_set_key_the_doc_names_exists():
    keys = set(valid_keys())
    named = set(SET_KEY.findall(DOC.read_text()))
    assert named, "the doc names no --set flag"
    assert named - keys == set(), f"--set keys in docs/paper-fidelity.md that the config lacks: {sorted(named - keys)}"


def test_table_rows_have_their_header_cell_count():
    bad, width = [], None
    for number, line in enumerate(DOC.read_text().splitlines(), 1):
        if not line.startswith("|"):
            width = None
            continue
        cells = line.strip().strip("|").count("|") + 1
        if width is None:
            width = cells
        elif cells != width:
            bad.append(f"line {number}: {cells} cells, header {width}")
    assert bad == [], "; ".join(bad)


def test_changing_rows_sit_in_one_section():
    text = DOC.read_text()
    sections = re.split(r"\n## ", text)
    holders = [s.splitlines()[0] for s in sections[1:] if "(changing)" in s]
    assert all(h.startswith("Changing") for h in holders), f"(changing) rows outside the Changing section: {holders}"


# A backticked config key or code name (`buffer_size`, `sac.train_freq`, `reward_shift="none"`), not a
# link or a flag; a value after "=" is dropped.
NAME = re.compile(r"`([A-Za-z_]\w*(?:\.\w+)*)(?:=[^`]*)?`")
TOKEN = re.compile(LINK.pattern + "|" + NAME.pattern)


def named_links(cell: str) -> list[tuple[str, str, int, int]]:
    """(name, path, lo, hi): each backticked name of a table cell with the first link after it there."""
    out, pending = [], []
    for m in TOKEN.finditer(cell):
        path, lo, hi, name = m.groups()
        if name:
            pending.append(name)
            continue
        out += [(n, path, int(lo), int(hi or lo)) for n in pending]
        pending = []
    return out


def test_named_links_pair_each_name_with_the_next_link_of_its_cell():
    cell = "16 envs x `train_freq` 4: `configs/a.toml:7`, `sac.gsde` `b.py:3-4`; `later` without a link"
    assert named_links(cell) == [("train_freq", "configs/a.toml", 7, 7), ("sac.gsde", "b.py", 3, 4)]
    assert named_links("`reward_shift=\"none\"` `configs/p.toml:8`") == [("reward_shift", "configs/p.toml", 8, 8)]


def test_each_linked_line_holds_the_name_its_cell_gives_it():
    wrong, checked = [], 0
    for number, line in enumerate(DOC.read_text().splitlines(), 1):
        if not line.startswith("|"):
            continue
        for cell in line.strip().strip("|").split("|"):
            for name, path, lo, hi in named_links(cell):
                checked += 1
                lines = (ROOT / path).read_text().splitlines()[lo - 1:hi]
                if not any(name.split(".")[-1] in text for text in lines):
                    wrong.append(f"line {number}: `{name}` is not on {path}:{lo}-{hi}")
    assert checked > 20, f"only {checked} named links checked; did the cell format change?"
    assert wrong == [], "links that miss what their row names in docs/paper-fidelity.md: " + "; ".join(wrong)
