"""sarl: low-dimensional state and action representations with MDP-homomorphism metrics.

Importing the package registers its gymnasium environments (``sarl/Maze6-v0`` and friends).
"""

from sarl_cli import envs  # noqa: F401  (registers the environments)
from sarl_cli.version import __version__

__all__ = ["__version__", "load_policy", "load_representation", "make_env", "make_vector_env"]


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


def __getattr__(name: str):
    """Lazy public API, so ``import sarl_cli`` (env registration) does not import torch."""
    if name == "load_representation":
        from sarl_cli.repr.api import load_representation

        return load_representation
    if name == "load_policy":
        from sarl_cli.policy.api import load_policy

        return load_policy
    if name in ("make_env", "make_vector_env"):
        from sarl_cli import wrappers

        return getattr(wrappers, name)
    raise AttributeError(f"module 'sarl_cli' has no attribute {name!r}")
