"""Environments: the registry of gymnasium ids and presets, and one module per env family."""

from sarl_cli.envs.registry import PRESETS, ResolvedEnv, register_all, resolve_env

register_all()

__all__ = ["PRESETS", "ResolvedEnv", "register_all", "resolve_env"]
