"""The runner of ``--algo plan``: solve the latent plan once from a dataset, evaluate it from
each seed's fixed starts at 0 env steps, and save each seed folder.

The plan depends on the representation and the dataset alone, so every seed of a group shares
one; the seeds differ only in their evaluation starts. It runs beside the RL loop, with the
same evaluator and seed files (:class:`~sarl_cli.policy.engine.group.SeedGroup`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from sarl_cli.checkpoint import with_prefix
from sarl_cli.data import load_dataset
from sarl_cli.errors import SarlError
from sarl_cli.policy.engine.group import SeedGroup
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.run_folder import EPISODES, EVALS


def plan_group(
    jobs: list[SeedJob],
    on_progress: Callable[[int], None] | None = None,
    on_eval: Callable[[int, dict[str, Any]], None] | None = None,
    on_status: Callable[[str | None], None] | None = None,
) -> list[dict[str, Any]]:
    """Solve and evaluate the plan of ``jobs``' seeds; returns each seed's checkpoint metadata.
    ``on_progress`` hears nothing: a plan takes no env step."""
    group = SeedGroup(jobs)
    group.evaluate.on_status = on_status
    try:
        for member in group.members:  # seeded as a learner's, so checkpoints repeat run to run
            member.reset(seed=member.seed)
        dataset, group.inputs["plan_dataset"] = plan_dataset(group)
        stats = group.agent.solve(dataset)
        for member, record in zip(group.members, group.evaluate(group.agent, 0), strict=True):
            member.logs.truncate_to({EPISODES: 0, EVALS: 0})
            member.last_eval = record | stats
            member.logs.add(EVALS, member.last_eval)
            if on_eval:
                on_eval(member.seed, member.last_eval)
        plan = with_prefix("agent", group.agent.member_state_dict(0))
        return group.save(complete=True, state=lambda index: plan)
    finally:
        group.close()


def plan_dataset(group: SeedGroup):
    """The dataset whose frames become the prototypes (``--data``, else the representation's
    own, which must not have changed since it learned), and how its checkpoints name it."""
    job = group.jobs[0]
    recorded = group.rep.metadata["inputs"]["dataset"]
    path = job.data_path or recorded["path"]
    dataset = load_dataset(path)
    if job.data_path is None and dataset.meta["fingerprint"] != recorded["fingerprint"]:
        raise SarlError(
            f"{path} is not the dataset the representation learned (it changed since; "
            "pass --data to plan from another dataset of the same env)"
        )
    return dataset, {"path": str(path), "fingerprint": dataset.meta["fingerprint"]}
