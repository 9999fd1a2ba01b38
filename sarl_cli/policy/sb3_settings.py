"""How ``--algo sb3:NAME`` finds its stable-baselines3 class and splits ``--set`` between
sarl's run settings and the class's own keyword arguments.

Apart from the SB3 agent (:mod:`sarl_cli.policy.agents.sb3`) so that the policy config can
validate settings without importing agents; stable-baselines3 itself is imported only when an
SB3 algorithm is asked for.
"""

from __future__ import annotations

import inspect
from typing import Any

from sarl_cli.errors import UsageError
from sarl_cli.policy.registry import SB3_MISSING, SB3_PREFIX, picks_env_actions

#: The PolicyConfig settings an SB3 run uses: its budget, seed, evaluation protocol, and how
#: the representation serves it. Every other key of ``--set`` is the algorithm's own.
RUN_SETTINGS = (
    "sb3_actions",
    "steps",
    "seed",
    "eval_every",
    "eval_episodes",
    "eval_epsilon",
    "encoder_precision",
    "latent_action_decoding",
)
#: Keyword arguments sarl sets itself for every SB3 algorithm.
_SET_BY_SARL = ("self", "policy", "env", "seed", "device", "verbose", "_init_setup_model")


def require_sb3() -> Any:
    """The ``stable_baselines3`` module, or one line on how to install it."""
    try:
        import stable_baselines3
    except ImportError:
        raise UsageError(f"--algo sb3:NAME {SB3_MISSING}") from None
    return stable_baselines3


def algorithm_class(algo: str) -> type:
    """The SB3 (or sb3-contrib) algorithm class ``sb3:NAME`` names."""
    sb3 = require_sb3()
    from stable_baselines3.common.base_class import BaseAlgorithm

    name = algo.removeprefix(SB3_PREFIX)
    modules = [sb3]
    try:
        import sb3_contrib

        modules.append(sb3_contrib)
    except ImportError:
        pass
    for module in modules:
        found = getattr(module, name, None)
        if isinstance(found, type) and issubclass(found, BaseAlgorithm):
            return found
    known = sorted(
        name
        for module in modules
        for name, value in vars(module).items()
        if isinstance(value, type) and issubclass(value, BaseAlgorithm)
    )
    raise UsageError(f"no SB3 algorithm {name!r}; known: {', '.join(known)}")


def algorithm_kwargs(algo: str) -> list[str]:
    """The keyword arguments of ``algo``'s class that ``--set`` may give (sarl sets the env,
    seed, device and verbosity itself)."""
    params = inspect.signature(algorithm_class(algo).__init__).parameters
    return [name for name in params if name not in _SET_BY_SARL]


def split_settings(algo: str, changes: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``--set`` for an SB3 algorithm: (sarl run settings, the algorithm's keyword arguments);
    a key that is neither is refused in one line naming both lists. A name both share (SB3's
    ``gamma``, ``batch_size``) is the algorithm's."""
    own_kwargs = algorithm_kwargs(algo)
    run = {k: v for k, v in changes.items() if k in RUN_SETTINGS and k not in own_kwargs}
    kwargs = {k: v for k, v in changes.items() if k in own_kwargs}
    unknown = sorted(set(changes) - set(run) - set(kwargs))
    if unknown:
        name = algo.removeprefix(SB3_PREFIX)
        raise UsageError(
            f"{algo} has no setting {unknown[0]!r}; sarl's run settings: "
            f"{', '.join(RUN_SETTINGS)}; {name}'s: {', '.join(own_kwargs)}"
        )
    return run, kwargs


def takes_env_actions(config) -> bool:
    """Whether ``config``'s SB3 algorithm acts in the env's own actions (DQN, or
    ``sb3_actions=env``), not in latent ones."""
    return picks_env_actions(config.algo) or config.sb3_actions == "env"
