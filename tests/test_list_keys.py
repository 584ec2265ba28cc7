"""`python -m guitar_jax.run --list-keys`: every `--set` key with its help line (the field's metadata)."""

from guitar_jax import run
from guitar_jax.config import key_help, valid_keys


def test_every_listed_key_has_a_help_line(capsys):
    assert run.main(["--list-keys"]) == 0
    rows = [line.split(None, 1) for line in capsys.readouterr().out.splitlines()]
    assert [row[0] for row in rows] == valid_keys()
    empty = [row[0] for row in rows if len(row) < 2 or not row[1].strip()]
    assert empty == [], f"keys without a help line: {empty}"
    assert dict((k, h.strip()) for k, h in rows)["sac.gamma"] == "discount factor"


def test_help_lines_are_one_short_line():
    long = {k: h for k, h in key_help().items() if "\n" in h or len(h) > 120}
    assert long == {}
