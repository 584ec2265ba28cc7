"""Lets Brax's own trainers (brax.training.agents.ppo / sac) run on this package's jax.

brax 0.14.2's trainers call `jax.device_put_replicated`, which jax 0.10 removed; this puts back
an equivalent (stack along a new leading axis, one slice per device) when it is missing.
"""

import jax
import jax.numpy as jnp
import numpy as np


def install_brax_shim() -> None:
    if hasattr(jax, "device_put_replicated"):
        return

    def device_put_replicated(x, devices):
        devices = list(devices)

        def rep(a):
            a = jnp.asarray(a)
            stacked = jnp.broadcast_to(a[None], (len(devices),) + a.shape)
            if len(devices) == 1:
                return jax.device_put(stacked, devices[0])
            mesh = jax.sharding.Mesh(np.array(devices), ("d",))
            return jax.device_put(stacked, jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("d")))

        return jax.tree_util.tree_map(rep, x)

    jax.device_put_replicated = device_put_replicated
