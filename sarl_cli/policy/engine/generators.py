"""A numpy generator's state as JSON and back, for the env generators a checkpoint records.

gymnasium gives every env a ``Generator``, but an env may keep a legacy ``RandomState`` as its
``np_random`` instead (dm_control's tasks do, and shimmy passes theirs on); its state is a
tuple holding an array, which JSON cannot hold as it is.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def generator_state(rng: np.random.Generator | np.random.RandomState) -> dict[str, Any]:
    """The state of ``rng`` as JSON-compatible data (:func:`restore_env_generator` restores
    an env's)."""
    if isinstance(rng, np.random.RandomState):
        name, key, position, has_gauss, gauss = rng.get_state(legacy=True)
        return {
            "legacy": name,
            "key": key.tolist(),
            "pos": int(position),
            "has_gauss": int(has_gauss),
            "cached_gaussian": float(gauss),
        }
    return rng.bit_generator.state


def restore_env_generator(env, state: dict[str, Any]) -> None:
    """Put the generator of ``env`` (an unwrapped env) back into a state
    :func:`generator_state` recorded: in place, so an env that shares its generator with its
    simulation (dm_control's task) keeps sharing it; a legacy state given to an env that has
    no RandomState yet (a fresh env, before its first reset) gives it one."""
    rng = env.np_random
    if "legacy" not in state:
        rng.bit_generator.state = state
        return
    if not isinstance(rng, np.random.RandomState):
        rng = env.np_random = np.random.RandomState()
    key = np.asarray(state["key"], np.uint32)
    rng.set_state(
        (state["legacy"], key, state["pos"], state["has_gauss"], state["cached_gaussian"])
    )
