"""guitar_jax's XLA:CPU flag (guitar_jax/_xla_flags.py): importing the package leaves XLA_FLAGS
alone; `prefer_eigen_dots()` opts in, takes effect, and never overrides a user's choice. Each
case runs in a fresh interpreter, since XLA reads XLA_FLAGS once."""

import json
import os
import subprocess
import sys

import pytest

from guitar_jax import _xla_flags

PROBE = """
import json, os, sys
before = os.environ.get("XLA_FLAGS")
{before}
import guitar_jax as gj
after_import = os.environ.get("XLA_FLAGS")
applied = {opt_in}
import jax, jax.numpy as jnp
w = jnp.ones((256, 256))
hlo = jax.jit(lambda x: x @ w).lower(w).compile().as_text()
print(json.dumps({{"before": before, "after_import": after_import, "applied": applied,
                  "xla_flags": os.environ.get("XLA_FLAGS"), "ynn_dot": "ynn" in hlo}}))
"""


def probe(env_updates: dict, before: str = "", opt_in: bool = True) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", _xla_flags.OPT_OUT)}
    env.update(env_updates)
    code = PROBE.format(before=before, opt_in="gj.prefer_eigen_dots()" if opt_in else "None")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300,
                         check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_import_changes_no_xla_flags_and_the_api_resolves():
    code = ("import os; b = os.environ.get('XLA_FLAGS'); import guitar_jax as gj; "
            "assert os.environ.get('XLA_FLAGS') == b, (b, os.environ.get('XLA_FLAGS')); "
            "print([m.__name__ for m in (gj.agents.sac, gj.agents.ppo, gj.agents.bc, gj.envs.wrapper, gj.resets, "
            "gj.data, gj.irl)])")
    for flags in (None, "--xla_cpu_multi_thread_eigen=false"):
        env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
        if flags:
            env["XLA_FLAGS"] = flags
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stderr
        assert out.stdout.split() == ["['guitar_jax.agents.sac',", "'guitar_jax.agents.ppo',", "'guitar_jax.agents.bc',",
                                      "'guitar_jax.envs.wrapper',", "'guitar_jax.resets',", "'guitar_jax.data',",
                                      "'guitar_jax.irl']"]


def test_without_opting_in_xla_flags_stay_unset():
    r = probe({}, opt_in=False)
    assert r["before"] is None and r["after_import"] is None and r["xla_flags"] is None


def test_opting_in_turns_ynnpack_dots_off_and_it_takes_effect():
    r = probe({})
    assert r["after_import"] is None and r["applied"] and r["xla_flags"] == _xla_flags.FLAG
    assert not r["ynn_dot"], "a compiled dot still went to YNNPACK"


@pytest.mark.slow
def test_opt_out_leaves_xla_flags_unset():
    # (On the 2-core Xeon the same dot then goes to YNNPACK; whether it does depends on the CPU.)
    r = probe({_xla_flags.OPT_OUT: "1"})
    assert not r["applied"] and r["xla_flags"] is None


@pytest.mark.slow
@pytest.mark.parametrize("user_flags", ["--xla_cpu_experimental_ynn_fusion_type=dot",
                                        "--xla_cpu_multi_thread_eigen=false --xla_cpu_experimental_ynn_fusion_type=dot"])
def test_a_users_own_ynn_setting_is_kept(user_flags):
    r = probe({"XLA_FLAGS": user_flags})
    assert not r["applied"] and r["xla_flags"] == user_flags


@pytest.mark.slow
def test_other_user_flags_are_kept_beside_it():
    r = probe({"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false"})
    assert r["after_import"] == "--xla_cpu_multi_thread_eigen=false"
    assert r["applied"] and r["xla_flags"] == f"--xla_cpu_multi_thread_eigen=false {_xla_flags.FLAG}"


@pytest.mark.slow
def test_not_applied_after_jax_started_its_backends():
    r = probe({}, before="import jax; jax.numpy.zeros(1).block_until_ready()")
    assert not r["applied"] and r["xla_flags"] is None
