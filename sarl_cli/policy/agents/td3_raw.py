"""``td3-raw``: TD3 on latent states acting in the env's own box, without an action
representation: the baseline that says what learning ψ_e and δ_d adds on continuous
actions.

It is :class:`~sarl_cli.policy.agents.td3.TD3` itself, networks, updates and checks included; only
its actions differ. The tanh actor's output in [−1, 1]^d is the env action rescaled, mapped
affinely onto the box (:class:`~sarl_cli.repr.latent_decoding.BoxScaling`), so the replay
stores env actions normalised to [−1, 1]^d, the start steps draw them uniformly in the box, and
exploration and target-smoothing noise are in units of half the box's width. Any
representation will do for the latent states (``mdp-h`` by default, as for DQN).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sarl_cli.actions import ActionSpace
from sarl_cli.errors import SarlError
from sarl_cli.policy.agents.td3 import TD3
from sarl_cli.policy.config import PolicyConfig

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation


class TD3Raw(TD3):
    """TD3 whose actions are the env's box, rescaled to [−1, 1]^d."""

    @classmethod
    def build(
        cls,
        config: PolicyConfig,
        rep: Representation,
        action_space: ActionSpace,
        device,
        seeds: list[int],
    ) -> TD3Raw:
        """TD3 on ``rep``'s latent states acting in the box ``action_space``."""
        if action_space.is_discrete:
            raise SarlError(
                f"td3-raw acts in a box of continuous actions, not {action_space.describe()} "
                "(use --algo td3 or dqn)"
            )
        return cls.in_env_box(config, rep, action_space, device, seeds)
