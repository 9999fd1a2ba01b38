"""Latent policy learning for a group of seeds, as one batched computation: act, store,
update, evaluate, log, checkpoint.

The S seeds of a group step S envs in lockstep (each resets on its own when its episode
ends), share one latent cache, one replay store, one loop of Python and one evaluation
rollout (:mod:`~sarl_cli.policy.engine.evaluation`). A seed's numbers depend on its seed alone: each
draws from its own generators, and every computation on its numbers is a call of its own
(:mod:`~sarl_cli.policy.engine.isolation`), so tests hold a seed run alone, among others and in a
worker process to identical logs. One seed is a group of one: there is no other loop. The
loop knows its agent only through :class:`~sarl_cli.policy.agents.protocol.Agent`: act,
update, and the member states it checkpoints.

Logs are JSON lines in each seed's folder (:mod:`~sarl_cli.policy.run_folder`):
``episodes.jsonl`` (episode, env_step, length, return, success) and ``evals.jsonl`` (greedy
evaluations from fixed start seeds, with the update metrics since the previous one, such as
``critic_loss``, averaged over every :data:`METRICS_EVERY`-th update). Both are appended only
when a resumable checkpoint is written, every ``checkpoint_every`` steps, at the same step for
every seed of the group. An episode in progress is recorded as how it started (the env's
generator state before its reset) and the env actions since, so ``--resume`` replays it to the
same state, checks that the replayed frame encodes to the recorded latent, and goes on with
the same future: no logged line is lost or repeated.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from sarl_cli.checkpoint import load_checkpoint, under_prefix, with_prefix
from sarl_cli.errors import SarlError
from sarl_cli.policy.config import extends, recorded_settings
from sarl_cli.policy.engine.env_actions import env_action
from sarl_cli.policy.engine.generators import restore_env_generator
from sarl_cli.policy.engine.group import SeedGroup
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.engine.replay import ReplayBuffer
from sarl_cli.policy.engine.seed_state import MetricMeans, SeedState
from sarl_cli.policy.run_folder import CHECKPOINT, EPISODES, EVALS

#: Update metrics are averaged over every METRICS_EVERY-th update: a sample that keeps their
#: bookkeeping off the hot path (adding them at every update cost TD3 about 4%). A prime, so
#: the sample does not alias with TD3's delayed actor updates (unless the delay is a multiple).
METRICS_EVERY = 7


def train_group(
    jobs: list[SeedJob],
    on_progress: Callable[[int], None] | None = None,
    on_eval: Callable[[int, dict[str, Any]], None] | None = None,
    on_status: Callable[[str | None], None] | None = None,
) -> list[dict[str, Any]]:
    """Train the seeds of ``jobs`` together to ``config.steps`` env steps each (the runner of
    every RL learner; :func:`~sarl_cli.policy.engine.backends.run_group` says what the
    callbacks hear); returns every seed's final checkpoint metadata, in job order."""
    group = LearningGroup(jobs)
    group.evaluate.on_status = on_status
    try:
        group.start()
        return group.train(on_progress, on_eval)
    finally:
        group.close()


class LearningGroup(SeedGroup):
    """A seed group of RL learners: a replay store, the update metrics' sums and the latent
    state of every seed's env, trained from step 0 or resumed from its checkpoints."""

    def __init__(self, jobs: list[SeedJob]) -> None:
        super().__init__(jobs)
        cfg = self.config
        action_shape, action_dtype = self.agent.replay_action
        capacity = min(cfg.buffer_size, cfg.steps // self.repeat)
        self.replay = ReplayBuffer(
            len(jobs), capacity, self.rep.latent_dim, action_shape, action_dtype
        )
        self.metrics = MetricMeans()
        self.rngs = [member.rng for member in self.members]
        self.latents = np.zeros((len(jobs), self.rep.latent_dim), np.float32)

    # -- starting -------------------------------------------------------------------------

    def start(self) -> None:
        """Resume the group from its seeds' checkpoints, or start every seed afresh."""
        resumed = [m.job.resume and (m.folder / CHECKPOINT).exists() for m in self.members]
        if any(resumed) and not all(resumed):
            raise SarlError("a group resumes all of its seeds or none (stage groups them so)")
        if all(resumed):
            self._resume()
            return
        for member in self.members:
            member.logs.truncate_to({EPISODES: 0, EVALS: 0})
        frames = [member.reset(seed=member.seed) for member in self.members]
        self.latents = self.encode([obs for obs, _ in frames], [info for _, info in frames])

    def _resume(self) -> None:
        """Continue from the checkpoints: weights, replay, RNGs, metric sums, open episodes;
        to more steps than they were trained for, where ``--resume --steps`` asks it."""
        metas, states = [], []
        for member in self.members:
            path = member.folder / CHECKPOINT
            meta, state = load_checkpoint(path, "policy")
            asked = member.job.config
            if recorded_settings(meta["config"]) != asked.to_dict():
                if not extends(meta["config"], asked):
                    raise SarlError(f"{path} was written with other settings; use --force")
                # the budget it had, not where it stopped: an interrupted run extends too
                trained = {"from_step": meta["config"]["steps"], "to_step": asked.steps}
                member.extensions = [*meta.get("extensions", []), trained]
            else:
                member.extensions = meta.get("extensions", [])
            if "open_episode" not in meta:
                raise SarlError(f"{path} was written by an older sarl; restart it with --force")
            metas.append(meta)
            states.append(state)
        steps = {meta["progress"]["env_step"] for meta in metas}
        if len(steps) != 1:
            raise SarlError(f"the seeds of one group were checkpointed at steps {sorted(steps)}")
        self.step = steps.pop()
        self.agent.load_member_state_dicts([under_prefix("agent", s) for s in states])
        metrics = [under_prefix("metrics", s) for s in states]
        self.metrics.load_seed_state_dicts(metrics, self.device)
        for index, member in enumerate(self.members):
            self.replay.load_seed_state_dict(index, under_prefix("replay", states[index]))
            self._resume_member(index, member, metas[index], states[index])

    def _resume_member(self, index: int, member: SeedState, meta: dict, state: dict) -> None:
        progress, episode = meta["progress"], meta["open_episode"]
        member.episode, member.last_eval = progress["episodes"], meta.get("last_eval")
        member.rng.bit_generator.state = meta["rng"]["numpy"]
        obs, info = member.replay_episode(episode["started"], episode["actions"])
        member.ep_return, member.ep_length = episode["return"], len(episode["actions"])
        restore_env_generator(member.env.unwrapped, meta["rng"]["env"])
        latent = self.encode([obs], [info])[0]
        if not np.array_equal(latent, state["latent"].numpy()):
            raise SarlError(
                f"seed {member.seed} cannot resume: its env did not replay the open episode to "
                "the checkpointed frame (not deterministic given its seed); use --force"
            )
        self.latents[index] = latent
        lines = {EPISODES: progress["episode_lines"], EVALS: progress["eval_lines"]}
        member.logs.truncate_to(lines)
        member.logs.replay_events()  # a fresh event file holds the whole logged history

    # -- training -------------------------------------------------------------------------

    def train(self, on_progress=None, on_eval=None) -> list[dict[str, Any]]:
        """Step every seed's env to ``config.steps``; returns the final checkpoints' metadata."""
        cfg = self.config
        reported = self.step
        while self.step < cfg.steps:
            self._group_step(on_eval)
            if on_progress and self.step - reported >= 100:
                on_progress(len(self.members) * (self.step - reported))
                reported = self.step
            if self.step % cfg.checkpoint_every == 0 and self.step < cfg.steps:
                self.save_all(complete=False)
        if on_progress and self.step > reported:
            on_progress(len(self.members) * (self.step - reported))
        return self.save_all(complete=True)

    def _group_step(self, on_eval) -> None:
        """Act, store and update for every seed, evaluate when due, then end the episodes
        that ended (each seed's env resets on its own)."""
        cfg = self.config
        mode = "random" if self.step < cfg.start_steps else "explore"
        latents = torch.from_numpy(self.latents).to(self.device)
        stored, actions = self.agent.act(latents, mode, self.rngs)
        outcomes = [m.step(env_action(a)) for m, a in zip(self.members, actions, strict=True)]
        next_latents = self.encode([o[0] for o in outcomes], [o[4] for o in outcomes])
        rewards = np.array([o[1] for o in outcomes], np.float32)
        terminated = np.array([o[2] for o in outcomes], np.float32)
        self.replay.add(self.latents, stored, rewards, next_latents, terminated)
        self.latents = next_latents
        self.step += self.repeat
        if self.step >= cfg.start_steps and self.replay.size >= cfg.batch_size:
            metrics = self.agent.update(self.replay.sample(cfg.batch_size, self.rngs, self.device))
            if (self.step // self.repeat) % METRICS_EVERY == 0:
                self.metrics.add(metrics)
        if cfg.evaluates_at(self.step):
            self._evaluate(on_eval)
        ended = [i for i, o in enumerate(outcomes) if o[2] or o[3]]
        for i in ended:
            member = self.members[i]
            member.logs.add(EPISODES, member.episode_record(self.step, outcomes[i][4]))
        if ended:
            starts = [self.members[i].reset() for i in ended]
            self.latents[ended] = self.encode([o for o, _ in starts], [i for _, i in starts])

    def _evaluate(self, on_eval) -> None:
        records = self.evaluate(self.agent, self.step)
        for member, record, means in zip(
            self.members, records, self.metrics.pop(len(self.members)), strict=True
        ):
            member.last_eval = record | means
            member.logs.add(EVALS, member.last_eval)
            if on_eval:
                on_eval(member.seed, member.last_eval)

    # -- saving ---------------------------------------------------------------------------

    def save_all(self, complete: bool) -> list[dict[str, Any]]:
        """Every seed's resumable checkpoint: agent, replay, metric sums, latent, open episode."""
        return self.save(complete, self._state, self._progress)

    @staticmethod
    def _progress(member: SeedState) -> dict[str, Any]:
        """The open episode, and each ``--resume --steps`` extension the seed has had."""
        extended = {"extensions": member.extensions} if member.extensions else {}
        return {"open_episode": member.open_episode(), **extended}

    def _state(self, index: int) -> dict[str, torch.Tensor]:
        state = with_prefix("agent", self.agent.member_state_dict(index))
        state |= with_prefix("replay", self.replay.seed_state_dict(index))
        state |= with_prefix("metrics", self.metrics.seed_state_dict(index))
        state["latent"] = torch.from_numpy(self.latents[index].copy())
        return state
