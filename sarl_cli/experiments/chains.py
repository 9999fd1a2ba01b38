"""Chains: the unit a reproduction runs, records and never repeats.

A chain is one representation fit with its dataset and every policy task that trains on it (a
fit no policy reads is a chain of its own). It fits in one time-limited job, it shares nothing
with another chain but its dataset, and its records (:mod:`sarl_cli.experiments.records`) are
written when all its tasks have finished: a chain killed part-way is redone, reusing what it
had finished in the work folder where that is still there.

A chain's *request* is what the scale asks of it (the dataset's recipe, the representation's
settings, each policy task's settings and seeds). A recorded chain whose request equals the
scale's, and whose policies trained on the representation it records, is finished: no machine
runs it again. A record is read as today's settings read it (:func:`request_read_today`), so a
setting added since, at the default that computes what the code computed before it existed,
leaves the records it does not change finished.
"""

from __future__ import annotations

import datetime as dt
import shlex
from dataclasses import dataclass
from pathlib import Path

from sarl_cli.checkpoint import file_sha256, load_sidecar
from sarl_cli.data import read_metadata
from sarl_cli.envs import resolve_env
from sarl_cli.errors import SarlError
from sarl_cli.experiments.cost import LINE, LOG, entry_of
from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.records import RecordStore, code_reference
from sarl_cli.experiments.tasks import Task
from sarl_cli.plotting.curves import read_log
from sarl_cli.policy.config import recorded_settings, what_it_reads
from sarl_cli.policy.run_folder import CHECKPOINT, EPISODES, EVALS, seed_folder
from sarl_cli.policy.seed_status import DONE
from sarl_cli.policy.seed_status import EXECUTION_SETTINGS as POLICY_EXECUTION
from sarl_cli.repr_config import ReprConfig


@dataclass(frozen=True)
class Chain:
    """One fit (``env``, ``method``, ``seed``) and the tasks that make it and read it."""

    name: str
    env: str
    method: str
    seed: int
    tasks: tuple[Task, ...]

    @property
    def policy_tasks(self) -> tuple[Task, ...]:
        return tuple(t for t in self.tasks if t.kind == "fit-policy")


class ChainIncomplete(SarlError):
    """A chain's artifacts are not all finished, or not made of one another."""


def build_chains(experiment: Experiment, tasks: list[Task]) -> list[Chain]:
    """The scale's chains, in the task graph's order of their fits."""
    by_name = {task.name: task for task in tasks}
    chains = []
    for fit in (t for t in tasks if t.kind == "fit-repr"):
        env, method, seed = fit.target
        readers = tuple(t for t in tasks if t.kind == "fit-policy" and t.deps == (fit.name,))
        collect = tuple(by_name[d] for d in fit.deps)
        name = experiment.representation(env, method, seed).stem
        chains.append(Chain(name, env, method, seed, (*collect, fit, *readers)))
    return chains


# -- what the scale asks ----------------------------------------------------------------------
def chain_request(experiment: Experiment, chain: Chain) -> dict:
    """What the scale asks of ``chain``, as JSON: equal requests make equal records."""
    ex, env = experiment, chain.env
    plan = ex.scale.plan(env)
    config = ex.repr_config(env, chain.method, chain.seed)
    policies = {}
    for task in chain.policy_tasks:
        group, repr_seed = task.target
        settings = ex.policy_config(group).to_dict()
        policies[group.name] = {
            "algo": group.algo,
            "env_id": ex.env_id(group.env),
            "distractors": group.distractors,
            "seeds": dict(ex.seed_parts(group))[repr_seed],
            "config": what_a_policy_computes(settings),
        }
    return {
        "dataset": {
            "env_id": resolve_env(ex.env_id(env)).env_id,
            "samples": plan.samples,
            "seed": 0,
            "frames": ex.frames(env),
        },
        "representation": config.what_it_computes(),
        "policies": policies,
    }


def what_a_policy_computes(settings: dict) -> dict:
    """A policy task's settings without those that say how it computes, which seed it is, or
    that its algorithm never reads."""
    return {
        k: v for k, v in what_it_reads(settings).items() if k not in (*POLICY_EXECUTION, "seed")
    }


def request_read_today(request: dict) -> dict | None:
    """A recorded request in today's settings: each setting added since it was recorded at
    its value from before (its default, or what ``from_checkpoint`` says), so that it compares
    equal to the scale's request when nothing it computes has changed; None where it names a
    setting that no longer exists."""
    try:
        representation = ReprConfig.from_checkpoint(request["representation"]).what_it_computes()
    except TypeError:
        return None
    policies = {}
    for name, policy in request["policies"].items():
        settings = recorded_settings(policy["config"])
        if settings is None:
            return None
        policies[name] = {**policy, "config": what_a_policy_computes(settings)}
    return {**request, "representation": representation, "policies": policies}


def recorded_state(store: RecordStore, experiment: Experiment, chain: Chain) -> str:
    """``done`` for a chain recorded with the scale's request and policies made of its
    representation; ``stale`` for one recorded with another request; ``new`` for none."""
    if not store.chain_path(chain.name).exists():
        return "new"
    record = store.read(chain.name)
    if request_read_today(record["request"]) != chain_request(experiment, chain):
        return "stale"
    sha = record["representation"]["sha256"]
    made_of_it = all(
        seed["sidecar"]["inputs"]["representation"]["sha256"] == sha
        for policy in record["policies"].values()
        for seed in policy["seeds"].values()
    )
    return "done" if made_of_it else "stale"


def chain_done(experiment: Experiment, chain: Chain) -> bool:
    """Whether every task of the chain is finished on the scale's current inputs, as
    ``experiment`` (a work folder or a records folder) tells it."""
    ex = experiment
    if not ex.repr_up_to_date(chain.env, chain.method, chain.seed):
        return False
    return all(ex.part_state(*task.target) == DONE for task in chain.policy_tasks)


# -- the record of a finished chain -----------------------------------------------------------
def relative_to_work(value, work: Path):
    """``value`` with every path inside ``work`` written relative to it, so a record names no
    machine's folders."""
    prefixes = sorted({f"{work}/", f"{work.resolve()}/"}, key=len, reverse=True)
    if isinstance(value, str):
        for prefix in prefixes:
            value = value.replace(prefix, "")
        return value
    if isinstance(value, dict):
        return {k: relative_to_work(v, work) for k, v in value.items()}
    if isinstance(value, list):
        return [relative_to_work(v, work) for v in value]
    return value


def _stored(codes: dict[str, dict], meta: dict, work: Path) -> dict:
    """Metadata as a record keeps it: paths relative to the work folder, the code by digest."""
    kept = dict(meta)
    if "code" in kept:
        kept["code"] = code_reference(kept["code"], codes)
    return relative_to_work(kept, work)


def task_target(experiment: Experiment, task: Task) -> tuple[Path, str | None]:
    """The artifact a task's command writes (``--out``), and for a policy task the seeds it
    names: what finds the task's lines in ``commands.log``."""
    if task.kind == "collect":
        return experiment.dataset(task.target[0]), None
    if task.kind == "fit-repr":
        return experiment.representation(*task.target), None
    group, repr_seed = task.target
    parts = experiment.seed_parts(group)
    which = None if len(parts) == 1 else ",".join(map(str, dict(parts)[repr_seed]))
    return experiment.policy_folder(group), which


def runs_task(experiment: Experiment, task: Task, command: str) -> bool:
    """Whether a logged ``sarl`` command line (``--out`` as typed, or relative to the work
    folder as a record keeps it) is a run of ``task``."""
    args = shlex.split(command)
    if len(args) < 2 or args[1] != task.kind or "--out" not in args:
        return False
    out, which = task_target(experiment, task)
    relative = out.relative_to(experiment.work).parts
    written = Path(args[args.index("--out") + 1]).parts
    named = args[args.index("--seed-list") + 1] if "--seed-list" in args else None
    return written[-len(relative) :] == relative and named == which


def logged_commands(experiment: Experiment, chain: Chain) -> list[dict]:
    """The ``commands.log`` lines that made the chain's artifacts as they are now: each
    task's last run, and every run that resumed it since its last fresh start (``--force``
    without ``--resume``): a policy task's seeds, a representation fit stopped part-way."""
    path = experiment.work / LOG
    lines = path.read_text().splitlines() if path.exists() else []
    matches = [m for m in map(LINE.match, lines) if m]
    found = []
    for task in chain.tasks:
        mine = []
        for match in matches:
            command = entry_of(match)["command"]
            if runs_task(experiment, task, command):
                args = shlex.split(command)
                fresh = "--force" in args and "--resume" not in args
                mine = [] if fresh else mine
                mine.append(match)  # drops what it redid
        found += [relative_to_work(entry_of(match), experiment.work) for match in mine]
    return found


def chain_record(
    experiment: Experiment, chain: Chain, points: dict[str, dict]
) -> tuple[dict, dict[str, dict]]:
    """The record of a finished chain, read from the work folder, and the code records it
    names by digest; raises :class:`ChainIncomplete` where any task is not finished on the
    scale's inputs, or a policy trained on another representation."""
    ex, work, codes = experiment, experiment.work, {}
    if not ex.dataset_up_to_date(chain.env):
        raise ChainIncomplete(f"{chain.name}: its dataset is not made")
    if not ex.repr_up_to_date(chain.env, chain.method, chain.seed):
        raise ChainIncomplete(f"{chain.name}: its representation is not made")
    checkpoint = ex.representation(chain.env, chain.method, chain.seed)
    sha = file_sha256(checkpoint)
    repr_meta = load_sidecar(checkpoint, "representation")
    policies = {}
    for task in chain.policy_tasks:
        group, repr_seed = task.target
        if ex.part_state(group, repr_seed) != DONE:
            raise ChainIncomplete(f"{chain.name}: {task.name} is not finished")
        seeds = {}
        for seed in dict(ex.seed_parts(group))[repr_seed]:
            folder = seed_folder(ex.policy_folder(group), seed)
            meta = load_sidecar(folder / CHECKPOINT, "policy")
            if meta["inputs"]["representation"]["sha256"] != sha:
                raise ChainIncomplete(f"{folder} trained on another representation")
            progress = meta["progress"]
            seeds[str(seed)] = {
                "sidecar": _stored(codes, meta, work),
                "evals": read_log(folder, EVALS, progress["eval_lines"]),
                "episodes": read_log(folder, EPISODES, progress["episode_lines"]),
            }
        policies[group.name] = {"task": task.name, "seeds": seeds}
    commands = logged_commands(ex, chain)
    cpus = list(dict.fromkeys(c["cpu"] for c in commands if c["cpu"]))
    record = {
        "scale": ex.scale.name,
        "chain": chain.name,
        "finished": dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat(),
        "machine": " and ".join(cpus) or "not recorded",
        "precision": repr_meta.get("precision", {}).get("used", "fp32"),
        "request": chain_request(ex, chain),
        "commands": commands,
        "dataset": _stored(codes, read_metadata(ex.dataset(chain.env)), work),
        "representation": {
            "path": str(checkpoint.relative_to(work)),
            "sha256": sha,
            "sidecar": _stored(codes, repr_meta, work),
        },
        "policies": policies,
        "points": points,
    }
    return record, codes
