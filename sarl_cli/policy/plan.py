"""Latent planning (``--algo plan``): value iteration in the MDP a representation's T̄ and R̄ define.

Beyond the paper, whose discussion names it as future work; the construction follows van der
Pol et al. 2020 (PRAE), the origin of the ``mdp-h`` baseline, and uses no env step:

- **Prototypes**: the latents φ_e(o) of the distinct frames of the representation's own dataset
  (``obs`` and ``next_obs``). Where there are more than ``n_prototypes`` (frames that never
  repeat, as on the robot), k-means on those latents gives ``n_prototypes`` centres instead.
- **Abstract MDP**: for prototype s̄ᵢ and env action a, x = ψ_e(s̄ᵢ, a) for methods with an action
  encoder (sarl plans with its own latent actions) and the one-hot a otherwise; the predicted
  next latent T̄(s̄ᵢ, x) is spread over the prototypes by a softmax kernel
  wᵢⱼ ∝ exp(−‖T̄(s̄ᵢ, x) − s̄ⱼ‖² / τ), PRAE's choice, which degrades gracefully where T̄ lands
  between prototypes (τ → 0 is nearest neighbour). τ is ``plan_temperature`` times the mean
  squared distance from each prototype to its nearest neighbour, so it does not depend on
  the latent space's scale. The reward is R̄(s̄ᵢ, x).
- **Terminal states**: a prototype is terminal when the frames it stands for ended episodes in
  the dataset (were the ``next_obs`` of terminated transitions; for k-means centres, most of
  their members did). Entering one ends the episode: its value is not bootstrapped.
- **Solve**: Q(i, a) = R̄ᵢₐ + γ Σⱼ wᵢₐⱼ (1 − terminalⱼ) Vⱼ, V = maxₐ Q, iterated from V = 0
  until max |ΔV| < ``plan_tolerance`` (γ is the policy config's ``gamma``).
- **Act**: s̄ = φ_e(o); for each a, R̄(s̄, xₐ) + γ Σⱼ k(T̄(s̄, xₐ), s̄ⱼ)(1 − terminalⱼ) Vⱼ with
  the same kernel; the greedy action is the argmax.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from sarl_cli.data import Dataset
from sarl_cli.data.frames import distinct_frames
from sarl_cli.errors import SarlError
from sarl_cli.policy.config import PolicyConfig

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation

#: Value iterations at most; with γ = 0.99 and rewards of at most 1, a tolerance of 1e-6 takes
#: about 2,000.
MAX_ITERATIONS = 10_000
#: Prototypes encoded per batch (batches of 256-512 are fastest on the development CPU).
ENCODE_BATCH = 512


class LatentPlanner:
    """A greedy policy from value iteration over prototypes of a frozen representation.

    Built with :meth:`build`, solved with :meth:`solve` (from the representation's dataset),
    then it acts like the learned agents (:class:`~sarl_cli.policy.agents.Agent`), but it
    learns from no env interaction: ``plans`` tells the training loop so.
    """

    plans = True
    action_dim = None
    replay_action = ((), np.int64)

    def __init__(self, config: PolicyConfig, rep: Representation, n_actions: int, device):
        self.config, self.rep, self.n_actions = config, rep, n_actions
        self.device = torch.device(device)
        self.prototypes = torch.zeros(0, rep.latent_dim)
        self.values = torch.zeros(0)
        self.terminal = torch.zeros(0, dtype=torch.bool)
        self.tau = torch.tensor(1.0)

    @classmethod
    def build(cls, config: PolicyConfig, rep: Representation, n_actions: int, device):
        """A planner on ``rep``, which must model both transitions and rewards."""
        if not all(callable(getattr(rep.model, name, None)) for name in ("transition", "reward")):
            raise SarlError(
                f"plan needs a latent transition and reward model; the {rep.method} "
                "representation has no R̄ (use sarl, mdp-h or d-mdp)"
            )
        return cls(config, rep, n_actions, device)

    # -- building and solving the abstract MDP ---------------------------------------------

    def solve(self, dataset: Dataset) -> dict[str, Any]:
        """Build the abstract MDP from ``dataset``'s frames and run value iteration on it;
        returns what it took (prototypes, iterations, seconds)."""
        started = time.perf_counter()
        frames, (obs_id, next_id) = distinct_frames(dataset["obs"], dataset["next_obs"])
        ended = np.zeros(len(frames), bool)
        ended[next_id[dataset["terminated"]]] = True
        latents = self._encode(frames)
        if len(latents) > self.config.n_prototypes:
            latents, ended = self._cluster(latents, ended)
        self.prototypes = torch.from_numpy(latents).to(self.device)
        self.terminal = torch.from_numpy(ended).to(self.device)
        self.tau = self._temperature(self.prototypes)
        rewards, weights = self._model(self.prototypes)  # (P, A), (P, A, P)
        iterations = self._value_iteration(rewards, weights)
        return {
            "plan_prototypes": len(latents),
            "plan_iterations": iterations,
            "plan_seconds": round(time.perf_counter() - started, 2),
        }

    def _encode(self, frames: np.ndarray) -> np.ndarray:
        starts = range(0, len(frames), ENCODE_BATCH)
        parts = [self.rep.encode(frames[i : i + ENCODE_BATCH]) for i in starts]
        return np.concatenate(parts).astype(np.float32)

    def _cluster(self, latents: np.ndarray, ended: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``n_prototypes`` k-means centres; a centre is terminal if most of its members are."""
        from sklearn.cluster import KMeans

        kmeans = KMeans(self.config.n_prototypes, n_init=1, random_state=self.config.seed)
        members = kmeans.fit_predict(latents)
        share = np.bincount(members, weights=ended, minlength=self.config.n_prototypes)
        size = np.bincount(members, minlength=self.config.n_prototypes)
        return kmeans.cluster_centers_.astype(np.float32), share > size / 2

    def _temperature(self, prototypes: torch.Tensor) -> torch.Tensor:
        squared = torch.cdist(prototypes, prototypes).square_()
        squared.fill_diagonal_(float("inf"))
        nearest = squared.min(dim=1).values
        finite = nearest[torch.isfinite(nearest)]
        scale = finite.mean() if len(finite) else torch.tensor(1.0)
        return (self.config.plan_temperature * scale).clamp_min(1e-12)

    @torch.no_grad()
    def _model(self, latents: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """R̄ (B, A) and the kernel weights (B, A, P) of T̄(s̄, xₐ) over the prototypes."""
        batch, actions = len(latents), torch.arange(self.n_actions, device=self.device)
        repeated = latents.repeat_interleave(self.n_actions, dim=0)
        all_actions = actions.repeat(batch)
        model = self.rep.model
        x = model.latent_action(repeated, all_actions)
        rewards = model.reward(repeated, x).reshape(batch, self.n_actions).float()
        predicted = model.predict_next(repeated, x).float()
        logits = -torch.cdist(predicted, self.prototypes).square_() / self.tau
        weights = torch.softmax(logits, dim=-1).reshape(batch, self.n_actions, -1)
        return rewards, weights

    def _value_iteration(self, rewards: torch.Tensor, weights: torch.Tensor) -> int:
        gamma, alive = self.config.gamma, (~self.terminal).float()
        values = torch.zeros(len(self.prototypes), device=self.device)
        iterations, change = 0, float("inf")
        while change >= self.config.plan_tolerance and iterations < MAX_ITERATIONS:
            updated = (rewards + gamma * weights @ (alive * values)).amax(dim=1)
            change = float((updated - values).abs().max())
            values, iterations = updated, iterations + 1
        self.values = values
        return iterations

    # -- acting ------------------------------------------------------------------------------

    @torch.no_grad()
    def q_values(self, latents: torch.Tensor) -> torch.Tensor:
        """(B, A): R̄(s̄, xₐ) + γ V(T̄(s̄, xₐ)) under the plan."""
        rewards, weights = self._model(latents.float())
        alive = (~self.terminal).float()
        return rewards + self.config.gamma * weights @ (alive * self.values)

    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        return self.q_values(latents).argmax(-1)

    def env_actions(self, latents: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        return greedy

    def act(self, latent: np.ndarray, explore: bool, rng: np.random.Generator | None):
        """The plan's greedy action (planning does not explore)."""
        action = int(self.greedy(torch.from_numpy(latent[None]).to(self.device))[0])
        return action, action

    def random_action(self, latent: np.ndarray, rng: np.random.Generator):
        action = int(rng.integers(self.n_actions))
        return action, action

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        raise SarlError("a latent plan learns from no env interaction; it has no update")

    reference_update = update

    # -- checkpoints ------------------------------------------------------------------------

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {
            "prototypes": self.prototypes.cpu(),
            "values": self.values.cpu(),
            "terminal": self.terminal.cpu(),
            "tau": self.tau.cpu(),
        }

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.prototypes = state["prototypes"].to(self.device)
        self.values = state["values"].to(self.device)
        self.terminal = state["terminal"].to(self.device)
        self.tau = state["tau"].to(self.device)
