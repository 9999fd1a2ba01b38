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
- **Observed transitions** (``plan_model=observed``, the default; ``learned`` is PRAE's model
  alone): wherever the dataset took action a from a frame of prototype i, the row (i, a) is
  the dataset's own: the mean observed reward and the empirical distribution of next
  prototypes, where a transition that ended its episode leads nowhere (no value is
  bootstrapped after it, whatever prototype its frame joined). T̄ and R̄ fill only the pairs
  it never tried. Why: on maze14 a sarl
  representation that passes every diagnostic (action accuracy 1.00, Hits@1 0.92) still plans
  to success 0.00 from T̄ and R̄ alone. R̄ underfits the goal reward (9 terminal transitions
  of 8000), and T̄'s 8% misses fall on moves into walls, which it predicts to succeed, so the
  plan walks into a wall forever. The dataset was collected anyway, and it already holds those
  facts; the latent space still decides which frames are the same state.
- **Untried pairs** (``plan_untried``): ``excluded``, the default, makes a pair the dataset
  never took no option where it took other actions from that prototype, in value iteration and
  in acting (batch-constrained, as BCQ constrains to the data's actions); ``model`` values it
  by T̄ and R̄ like any other (with ``plan_model=learned``, PRAE's plan). Why: on maze14, with
  ``model``, the plans of all three recorded sarl representations failed from the same 45 of
  195 starts, each stuck at one bottom-edge cell whose SE move leaves the grid: the dataset
  never tried it there, and T̄, which never saw it, predicts a move. Excluded, they reach the
  goal from all 195 by shortest paths.
- **Terminal states**: a prototype is terminal when most of the frames it stands for ended
  episodes in the dataset (were the ``next_obs`` of terminated transitions). Entering one, by
  an observed transition or by T̄'s prediction, ends the episode: its value is not
  bootstrapped. The observed rows also end where their transitions did, because k-means can
  put a goal frame among others that did not end an episode: counted as an entry into that
  non-terminal prototype, the goal's reward is collected again and again (on robot3, with 6
  goal entries in 10,000 transitions, the values so reached 100, the reward's 1/(1 − γ)).
- **Solve**: Q(i, a) = R̄ᵢₐ + γ Σⱼ wᵢₐⱼ (1 − terminalⱼ) Vⱼ, V = maxₐ Q, iterated from V = 0
  until max |ΔV| < ``plan_tolerance`` (γ is the policy config's ``gamma``).
- **Act**: s̄ = φ_e(o); the prototypes' Q(i, a), weighted by the same kernel around s̄
  (k(s̄, s̄ᵢ) ∝ exp(−‖s̄ − s̄ᵢ‖² / τ)); the greedy action is the argmax over the options of the
  prototype nearest s̄. On a maze, whose frames are the prototypes, this is the plan's own row.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import torch

from sarl_cli.actions import ActionSpace
from sarl_cli.data import Dataset
from sarl_cli.data.frames import distinct_frames
from sarl_cli.errors import SarlError
from sarl_cli.policy.agents.protocol import seed_parts
from sarl_cli.policy.config import PolicyConfig

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation

#: Value iterations at most; with γ = 0.99 and rewards of at most 1, a tolerance of 1e-6 takes
#: about 2,000.
MAX_ITERATIONS = 10_000
#: Prototypes encoded per batch (batches of 256-512 are fastest on the development CPU).
ENCODE_BATCH = 512


class Transitions(NamedTuple):
    """The dataset's transitions between prototypes (indices), with their actions, rewards and
    whether they ended their episode."""

    source: np.ndarray
    action: np.ndarray
    target: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray


def terminal_prototypes(member: np.ndarray, ended_frames: np.ndarray) -> np.ndarray:
    """A prototype is terminal when most of its frames ended an episode in the dataset (were
    the ``next_obs`` of a terminated transition); ``member`` maps frames to prototypes."""
    ended = np.zeros(len(member), bool)
    ended[ended_frames] = True
    count = member.max(initial=-1) + 1
    share = np.bincount(member, weights=ended, minlength=count)
    return share > np.bincount(member, minlength=count) / 2


class LatentPlanner:
    """A greedy policy from value iteration over prototypes of a frozen representation.

    Built with :meth:`build`, solved with :meth:`solve` (from the representation's dataset),
    then it acts greedily like a trained agent
    (:class:`~sarl_cli.policy.agents.protocol.Policy`). It learns from no env interaction, so
    it is no RL learner: its runner (:mod:`sarl_cli.policy.runners.planning`) solves it once
    and evaluates it, beside the RL loop.
    """

    action_dim = None

    def __init__(self, config: PolicyConfig, rep: Representation, n_actions: int, device):
        self.config, self.rep, self.n_actions = config, rep, n_actions
        self.device = torch.device(device)
        self.prototypes = torch.zeros(0, rep.latent_dim)
        self.q_table = torch.zeros(0, n_actions)
        self.terminal = torch.zeros(0, dtype=torch.bool)
        self.options = torch.zeros(0, n_actions, dtype=torch.bool)
        self.tau = torch.tensor(1.0)

    @classmethod
    def build(
        cls,
        config: PolicyConfig,
        rep: Representation,
        action_space: ActionSpace,
        device,
        seeds: list[int],
    ):
        """A planner on ``rep``, which must model both transitions and rewards; one plan
        serves every seed (it depends on the representation and dataset alone)."""
        if not all(callable(getattr(rep.model, name, None)) for name in ("transition", "reward")):
            raise SarlError(
                f"plan needs a latent transition and reward model; the {rep.method} "
                "representation has no R̄ (use sarl, mdp-h or d-mdp)"
            )
        return cls(config, rep, action_space.n, device)

    # -- building and solving the abstract MDP ---------------------------------------------

    def solve(self, dataset: Dataset) -> dict[str, Any]:
        """Build the abstract MDP from ``dataset``'s frames and run value iteration on it;
        returns what it took (prototypes, observed share, iterations, seconds)."""
        started = time.perf_counter()
        frames, (obs_id, next_id) = distinct_frames(dataset["obs"], dataset["next_obs"])
        latents = self._encode(frames)
        member = np.arange(len(frames))  # each frame's prototype
        if len(latents) > self.config.n_prototypes:
            latents, member = self._cluster(latents)
        terminated = np.asarray(dataset["terminated"], bool)
        transitions = Transitions(
            source=member[obs_id],
            action=np.asarray(dataset["action"], np.int64),
            target=member[next_id],
            reward=np.asarray(dataset["reward"], np.float32),
            terminated=terminated,
        )
        ended = terminal_prototypes(member, next_id[terminated])
        self.prototypes = torch.from_numpy(latents).to(self.device)
        self.terminal = torch.from_numpy(ended).to(self.device)
        self.tau = self._temperature(self.prototypes)
        rewards, weights = self._model(self.prototypes)  # (P, A), (P, A, P)
        counts, reward_sum, visits = self._tally(transitions)
        observed = 0.0
        if self.config.plan_model == "observed":
            observed = self._observe(rewards, weights, counts, reward_sum, visits)
        self.options = self._options(visits.view(-1, self.n_actions) > 0)
        iterations = self._value_iteration(rewards, weights)
        stats = {
            "plan_prototypes": len(latents),
            "plan_observed_share": round(observed, 4),
            "plan_iterations": iterations,
            "plan_seconds": round(time.perf_counter() - started, 2),
        }
        if self.config.plan_untried == "excluded":
            stats["plan_excluded_share"] = round(float((~self.options).float().mean()), 4)
        return stats

    def _encode(self, frames: np.ndarray) -> np.ndarray:
        starts = range(0, len(frames), ENCODE_BATCH)
        parts = [self.rep.encode(frames[i : i + ENCODE_BATCH]) for i in starts]
        return np.concatenate(parts).astype(np.float32)

    def _cluster(self, latents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``n_prototypes`` k-means centres, and each latent's centre."""
        from sklearn.cluster import KMeans

        # A fixed k-means seed: the abstract MDP is the run's, not a policy seed's.
        kmeans = KMeans(self.config.n_prototypes, n_init=1, random_state=0)
        members = kmeans.fit_predict(latents)
        return kmeans.cluster_centers_.astype(np.float32), members

    def _tally(self, seen: Transitions) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """How often the dataset went on from each (prototype, action) to each prototype
        without ending its episode, (P·A, P); the rewards it summed there, (P·A,); and how
        often it took each pair, ended or not, (P·A,)."""
        n, actions = len(self.prototypes), self.n_actions
        pair = torch.from_numpy(seen.source * actions + seen.action).to(self.device)
        went_on = torch.from_numpy(~seen.terminated).to(self.device)
        target = torch.from_numpy(seen.target).to(self.device)
        counts = torch.zeros(n * actions, n, device=self.device)
        ones = torch.ones(int(went_on.sum()), device=self.device)
        counts.index_put_((pair[went_on], target[went_on]), ones, accumulate=True)
        reward_sum = torch.zeros(n * actions, device=self.device)
        reward_sum.index_add_(0, pair, torch.from_numpy(seen.reward).to(self.device))
        visits = torch.bincount(pair, minlength=n * actions).float()
        return counts, reward_sum, visits

    def _observe(
        self,
        rewards: torch.Tensor,
        weights: torch.Tensor,
        counts: torch.Tensor,
        reward_sum: torch.Tensor,
        visits: torch.Tensor,
    ) -> float:
        """Replace, in place, the model's rewards and next-prototype weights of every
        (prototype, action) the dataset took by the mean reward and the empirical next-prototype
        distribution it observed there (its rows sum to the share of the pair's transitions
        that went on); returns the share of pairs so replaced."""
        n = weights.shape[0]
        taken = visits > 0
        flat_rewards, flat_weights = rewards.view(-1), weights.view(n * self.n_actions, n)
        flat_rewards[taken] = reward_sum[taken] / visits[taken]
        flat_weights[taken] = counts[taken] / visits[taken, None]
        return float(taken.float().mean())

    def _options(self, tried: torch.Tensor) -> torch.Tensor:
        """(P, A): the actions the plan may take from each prototype, under ``plan_untried``:
        all, or the ones the dataset ``tried`` there (all where it tried none)."""
        if self.config.plan_untried == "model":
            return torch.ones_like(tried)
        return tried | ~tried.any(dim=1, keepdim=True)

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
        """Solve for V, and keep each prototype's Q(i, a) for acting."""
        gamma, alive = self.config.gamma, (~self.terminal).float()
        values = torch.zeros(len(self.prototypes), device=self.device)
        iterations, change = 0, float("inf")
        while change >= self.config.plan_tolerance and iterations < MAX_ITERATIONS:
            q = rewards + gamma * weights @ (alive * values)
            updated = q.masked_fill(~self.options, -torch.inf).amax(dim=1)
            change = float((updated - values).abs().max())
            values, iterations = updated, iterations + 1
        self.q_table = rewards + gamma * weights @ (alive * values)
        return iterations

    # -- acting ------------------------------------------------------------------------------

    @torch.no_grad()
    def q_values(self, latents: torch.Tensor) -> torch.Tensor:
        """(..., A): the prototypes' Q(i, a), weighted by the kernel around each latent; −inf
        for an action that is no option of the nearest prototype's."""
        flat = latents.reshape(-1, latents.shape[-1]).float()
        logits = -torch.cdist(flat, self.prototypes).square_() / self.tau
        q = torch.softmax(logits, dim=-1) @ self.q_table
        q = q.masked_fill(~self.options[logits.argmax(dim=-1)], -torch.inf)
        return q.view(*latents.shape[:-1], -1)

    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        """(S, B, dim s̄) -> (S, B) actions, each seed's rows weighed in a call of their own."""
        return torch.stack([self.q_values(part).argmax(-1) for part in seed_parts(latents)])

    def env_actions(self, latents: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        return greedy

    # -- checkpoints ------------------------------------------------------------------------

    def member_state_dict(self, index: int) -> dict[str, torch.Tensor]:
        """The plan, the same for every seed."""
        return {
            "prototypes": self.prototypes.cpu(),
            "q_table": self.q_table.cpu(),
            "terminal": self.terminal.cpu(),
            "options": self.options.cpu(),
            "tau": self.tau.cpu(),
        }

    def load_member_state_dicts(self, states: list[dict[str, torch.Tensor]]) -> None:
        state = states[0]
        self.prototypes = state["prototypes"].to(self.device)
        self.q_table = state["q_table"].to(self.device)
        self.terminal = state["terminal"].to(self.device)
        # a plan saved before plan_untried existed lets every action be taken
        options = state.get("options", torch.ones_like(self.q_table, dtype=torch.bool))
        self.options = options.to(self.device)
        self.tau = state["tau"].to(self.device)
