"""Chains longer than a whole job of a budget: a local job runs them part-way (each task while
it fits, a policy task until the deadline, stopped as a Ctrl-C stops it), and a later job on the
same work folder goes on from what is left; a command stopped at its deadline takes its worker
processes with it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from sarl_cli.experiments import cost, runner
from sarl_cli.experiments.chains import Chain
from sarl_cli.experiments.estimates import Estimate, share_left
from sarl_cli.experiments.records import RecordStore
from sarl_cli.experiments.tasks import Task
from sarl_cli.policy.seed_status import RESTART, RESUME


def gone(pid: int) -> bool:
    """Whether ``pid`` has exited (a zombie no init reaps counts as exited)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return True
    return state in ("Z", "X")


def wait_gone(pid: int, seconds: float = 10.0) -> bool:
    ends = time.monotonic() + seconds
    while time.monotonic() < ends:
        if gone(pid):
            return True
        time.sleep(0.05)
    return False


@pytest.fixture(autouse=True)
def _commands_hear_ctrl_c():
    """As ``sarl reproduce`` does before it starts a command, however the suite was started
    (a background job ignores SIGINT); the suite's own handler comes back after each test."""
    before = signal.getsignal(signal.SIGINT)
    cost.let_commands_hear_ctrl_c()
    yield
    signal.signal(signal.SIGINT, before)


def test_a_background_runner_still_stops_its_commands_with_a_ctrl_c():
    """Started as ``nohup sarl reproduce … &``, the runner ignores SIGINT and so would its
    commands; it stays deaf itself, but a deadline's Ctrl-C stops its command well before the
    kill that follows the grace."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # what a shell's background job starts with
    cost.let_commands_hear_ctrl_c()
    assert signal.getsignal(signal.SIGINT) not in (signal.SIG_IGN, signal.default_int_handler)
    started = time.monotonic()
    sleeper = [sys.executable, "-c", "import time; time.sleep(60)"]
    ran = cost.run_measured(sleeper, stop_at=time.time() + 1.0)
    assert ran.stopped and ran.code != 0 and ran.code != -signal.SIGKILL
    assert time.monotonic() - started < cost.STOP_GRACE_SECONDS / 2


def test_a_command_stopped_at_its_deadline_takes_its_workers_with_it(tmp_path):
    """The command gets a Ctrl-C at its deadline, and so does the worker it started (as a
    terminal's Ctrl-C reaches a whole process group); a run without a deadline is untouched."""
    child_pid = tmp_path / "worker.pid"
    script = (
        "import subprocess, sys, time\n"
        "worker = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'])\n"
        f"open({str(child_pid)!r}, 'w').write(str(worker.pid))\n"
        "time.sleep(60)\n"
    )
    started = time.monotonic()
    ran = cost.run_measured([sys.executable, "-c", script], stop_at=time.time() + 2.0)
    assert ran.stopped and ran.code != 0
    assert time.monotonic() - started < 30
    assert wait_gone(int(child_pid.read_text()))
    quick = cost.run_measured([sys.executable, "-c", "pass"], stop_at=time.time() + 60)
    assert quick.code == 0 and not quick.stopped


def test_a_command_that_ignores_the_ctrl_c_is_killed_after_the_grace(monkeypatch):
    monkeypatch.setattr(cost, "STOP_GRACE_SECONDS", 1.0)
    stubborn = "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(60)"
    started = time.monotonic()
    ran = cost.run_measured([sys.executable, "-c", stubborn], stop_at=time.time() + 1.0)
    assert ran.stopped and ran.code == -9
    assert time.monotonic() - started < 30


def test_stopping_every_running_command_at_once_is_what_a_ctrl_c_of_the_runner_does():
    sleeper = [sys.executable, "-c", "import time; time.sleep(60)"]
    process = subprocess.Popen(sleeper, process_group=0)  # as run_measured starts one
    with cost.Deadline(process.pid, time.time() + 3600):
        assert len(cost.Deadline.running) == 1
        cost.Deadline.stop_all()
        process.wait(timeout=30)
    assert process.returncode != 0 and not cost.Deadline.running


# -- the scheduler, without commands ------------------------------------------------------------
def policy_task(name: str) -> Task:
    return Task(name, "fit-policy", (SimpleNamespace(algo="td3"), 0), cpus=2)


def fit_task(name: str, method: str = "sarl") -> Task:
    return Task(name, "fit-repr", ("maze6", method, 0))


class FakeJob:
    """A job of ``job`` minutes whose tasks take ``minutes`` (0: finished), each task given a
    deadline stopped there where it needs more time than is left, unless ``finishes`` names
    it (it ended sooner than estimated); it records what ran and how. Its fits have 20
    epochs, ``epochs_done`` of them kept."""

    def __init__(self, tmp_path: Path, minutes: dict[str, float], job: float, finishes=()):
        self.minutes, self.finishes, self.calls = dict(minutes), set(finishes), []
        self.store = RecordStore(tmp_path / "records")
        self.deadline = time.time() + job * 60
        self.job = job
        self.epochs_done = 0

    def plan(self, chains: list[Chain]) -> runner.ChainRun:
        def estimate(chain: Chain) -> Estimate:
            return Estimate(sum(self.minutes[t.name] for t in chain.tasks), "model")

        estimates = {c.name: estimate(c) for c in chains}
        experiment = SimpleNamespace(
            work=Path("w"),
            scale=SimpleNamespace(plan=lambda env: SimpleNamespace(epochs=20)),
            repr_epochs_done=lambda env, method, seed: self.epochs_done,
        )
        return runner.ChainRun(
            experiment, None, self.store, estimates, self.deadline,
            1.0, self.job, estimate, lambda task: self.minutes[task.name],
        )  # fmt: skip

    def run_task(self, task, decide, work, quiet, stop_at=None):
        self.calls.append((task.name, stop_at))
        left = None if stop_at is None else (stop_at - time.time()) / 60
        stopped = (
            left is not None and self.minutes[task.name] > left and task.name not in self.finishes
        )
        if not stopped:
            self.minutes[task.name] = 0.0
        return runner.Outcome(task.name, True, stopped=stopped)


@pytest.fixture
def job(tmp_path, monkeypatch):
    from sarl_cli.experiments import chains, figures

    def make(minutes, job_minutes, finishes=()):
        fake = FakeJob(tmp_path, minutes, job_minutes, finishes)
        monkeypatch.setattr(runner, "run_task", fake.run_task)
        return fake

    def record(ex, chain, points):
        return {
            "chain": chain.name,
            "request": {"dataset": {}},
            "dataset": {"fingerprint": "f"},
        }, {}

    monkeypatch.setattr(figures, "fit_points", lambda *args: {})
    monkeypatch.setattr(chains, "chain_record", record)
    return make


def test_a_chain_longer_than_a_job_runs_its_fit_then_its_policies_until_the_deadline(job, capsys):
    """The fit fits, so it runs to its end; the policy task runs until the deadline and is
    stopped there; the chain is left part-way, unrecorded, naming where it stopped."""
    fake = job({"fit-repr a": 20, "fit-policy a": 300}, job_minutes=60)
    chain = Chain("a", "maze6", "sarl", 0, (fit_task("fit-repr a"), policy_task("fit-policy a")))
    plan = fake.plan([chain])
    assert runner.run_chains_local([chain], plan, jobs=1) == []
    assert fake.calls == [("fit-repr a", fake.deadline), ("fit-policy a", fake.deadline)]
    assert plan.part_way == {"a": "fit-policy a"} and fake.store.names() == []
    out = capsys.readouterr().out
    assert "part-way: a, estimated 320 min, more than a whole job of 60 min; from fit-repr a" in out
    assert "left part-way: a at fit-policy a (stopped at the deadline; its seeds resume)" in out


def test_a_chain_that_runs_over_its_estimate_is_stopped_at_the_deadline(job, capsys):
    """A chain admitted whole (its estimate fits) whose policy task takes longer than
    estimated stops at the deadline like a part-way one, unrecorded, and resumes later: the
    budget is a promise about when the job ends."""
    fake = job({"fit-policy a": 10}, job_minutes=60)
    chain = Chain("a", "maze6", "sarl", 0, (policy_task("fit-policy a"),))
    plan = fake.plan([chain])
    plan.reestimate = None  # the estimate stays at 10 minutes
    fake.minutes["fit-policy a"] = 300  # what it really takes
    assert runner.run_chains_local([chain], plan, jobs=1) == []
    assert fake.calls == [("fit-policy a", fake.deadline)]
    assert plan.part_way == {"a": "fit-policy a"} and fake.store.names() == []
    assert "left part-way: a at fit-policy a (stopped at the deadline" in capsys.readouterr().out


def test_the_chains_a_job_can_finish_run_before_one_longer_than_a_job(job):
    """A long chain first in the claims' order still waits for the short one behind it: run
    part-way it would hold the job's one slot until the deadline."""
    fake = job({"fit-policy long": 300, "fit-policy short": 10}, job_minutes=60)
    chains = [
        Chain("long", "maze6", "sarl", 0, (policy_task("fit-policy long"),)),
        Chain("short", "maze6", "sarl", 1, (policy_task("fit-policy short"),)),
    ]
    fake.finishes = {"fit-policy short"}
    plan = fake.plan(chains)
    assert runner.run_chains_local(chains, plan, jobs=1) == ["short"]
    assert [name for name, _ in fake.calls] == ["fit-policy short", "fit-policy long"]
    assert plan.part_way == {"long": "fit-policy long"}


def test_a_later_job_goes_on_from_what_is_left_and_records_the_chain(job):
    """The fit is finished in the work folder (0 minutes left), so the next job starts at the
    policy task; when the policy task ends before the deadline the chain is recorded."""
    fake = job({"fit-repr a": 0, "fit-policy a": 300}, job_minutes=60, finishes={"fit-policy a"})
    chain = Chain("a", "maze6", "sarl", 0, (fit_task("fit-repr a"), policy_task("fit-policy a")))
    assert runner.run_chains_local([chain], fake.plan([chain]), jobs=1) == ["a"]
    assert fake.calls == [("fit-repr a", fake.deadline), ("fit-policy a", fake.deadline)]
    assert fake.store.names() == ["a"]


def test_a_reference_fit_longer_than_a_whole_job_never_starts_because_it_cannot_resume(job, capsys):
    fake = job({"fit-repr b": 90, "fit-policy b": 10}, job_minutes=60)
    first = fit_task("fit-repr b", method="oracle")
    chain = Chain("b", "maze6", "oracle", 0, (first, policy_task("fit-policy b")))
    assert runner.run_chains_local([chain], fake.plan([chain]), jobs=1) == []
    assert fake.calls == []
    assert (
        "not started: b, estimated 100 min, fit-repr b needs 90 min, more than a whole job of 60 "
        "min, and cannot resume" in capsys.readouterr().out
    )


def test_a_learned_fit_longer_than_a_whole_job_runs_until_the_deadline_and_keeps_its_epochs(
    job, capsys
):
    """A robot8 fit of 150 minutes in 60-minute jobs: each job trains it until the deadline
    (its partial fit keeps the epochs); the job whose slice holds what is left finishes it and
    records the chain."""
    fake = job({"fit-repr b": 150, "fit-policy b": 10}, job_minutes=60)
    chain = Chain("b", "maze6", "sarl", 0, (fit_task("fit-repr b"), policy_task("fit-policy b")))
    assert runner.run_chains_local([chain], fake.plan([chain]), jobs=1) == []
    assert fake.calls == [("fit-repr b", fake.deadline)]
    out = capsys.readouterr().out
    assert "left part-way: b at fit-repr b (stopped at the deadline; its epochs are kept)" in out
    fake = job({"fit-repr b": 30, "fit-policy b": 10}, job_minutes=60)  # a later job
    assert runner.run_chains_local([chain], fake.plan([chain]), jobs=1) == ["b"]
    assert [name for name, _ in fake.calls] == ["fit-repr b", "fit-policy b"]


def test_a_fit_is_started_part_way_only_for_two_of_its_epochs(job, capsys):
    """Of a 20-epoch fit with 10 epochs kept, 200 minutes are left: 20 an epoch, so a slice
    starts only with 40 minutes left (a shorter one would keep at most one epoch)."""
    fake = job({"fit-repr f": 200}, job_minutes=60)
    fake.epochs_done = 10
    chain = Chain("f", "maze6", "sarl", 0, (fit_task("fit-repr f"),))
    plan = fake.plan([chain])
    plan.deadline = time.time() + 35 * 60
    assert runner.run_chains_local([chain], plan, jobs=1) == [] and fake.calls == []
    assert "min left, under the 40 of a slice" in capsys.readouterr().out
    plan.deadline = time.time() + 45 * 60
    assert runner.run_chains_local([chain], plan, jobs=1) == []
    assert fake.calls == [("fit-repr f", plan.deadline)]


def test_a_part_way_chain_stops_before_a_fit_that_no_longer_fits(job, capsys):
    """A reference fit after a long policy task: the policy task ended early, but the fit
    left no longer fits the time left, so the chain stops before it rather than overrun."""
    minutes = {"fit-policy c": 100, "fit-repr c": 59}
    fake = job(minutes, job_minutes=60, finishes={"fit-policy c"})
    last = fit_task("fit-repr c", method="oracle")
    chain = Chain("c", "maze6", "oracle", 0, (policy_task("fit-policy c"), last))
    plan = fake.plan([chain])
    fake.deadline = plan.deadline = time.time() + 30 * 60  # half the job has gone
    assert runner.run_chains_local([chain], plan, jobs=1) == []
    assert [name for name, _ in fake.calls] == ["fit-policy c"]
    assert plan.part_way == {"c": "fit-repr c"}
    assert "fit-repr c needs 59 min, 30 min left in the budget" in capsys.readouterr().out


def test_no_policy_slice_starts_in_the_last_minutes(job, capsys):
    fake = job({"fit-policy d": 300}, job_minutes=60)
    chain = Chain("d", "maze6", "sarl", 0, (policy_task("fit-policy d"),))
    plan = fake.plan([chain])
    plan.deadline = time.time() + 5 * 60
    assert runner.run_chains_local([chain], plan, jobs=1) == [] and fake.calls == []
    assert "5.0 min left, under the 10 of a slice" in capsys.readouterr().out


def test_a_resumable_task_that_fits_the_time_left_starts_under_a_slice(job):
    """The slice keeps a part-way run from being too short to keep anything; a task that
    ends in the time left needs none."""
    fake = job({"fit-policy d": 300, "fit-repr d": 4}, job_minutes=60)
    chain = Chain("d", "maze6", "sarl", 0, (fit_task("fit-repr d"), policy_task("fit-policy d")))
    plan = fake.plan([chain])
    plan.deadline = time.time() + 6 * 60
    fit, policy = chain.tasks
    assert plan.why_not_start(fit) is None
    assert plan.why_not_start(policy).endswith("min left, under the 10 of a slice")


def test_a_ray_run_never_runs_a_chain_part_way(job, capsys):
    fake = job({"fit-policy e": 300}, job_minutes=60)
    chain = Chain("e", "maze6", "sarl", 0, (policy_task("fit-policy e"),))
    assert fake.plan([chain]).admit(chain, part_way=False) is None
    assert "more than a whole job of 60 min" in capsys.readouterr().out


# -- what a resumed policy task has left ---------------------------------------------------------
def test_a_resumed_policy_task_is_estimated_by_the_steps_its_seeds_have_left(tmp_path):
    """Two seeds of 1000 steps each, one at 600 and one at 200: 60% of the work is left; a
    task that starts over counts whole."""
    checkpoints = [tmp_path / f"seed-{k}" / "checkpoint.pt" for k in range(3)]
    for checkpoint, step in zip(checkpoints[:2], (600, 200), strict=True):
        checkpoint.parent.mkdir()
        progress = {"complete": False, "env_step": step}
        Path(f"{checkpoint}.json").write_text(json.dumps({"progress": progress}))
    state = [RESUME]
    ex = SimpleNamespace(
        part_state=lambda group, repr_seed: state[0],
        policy_config=lambda group: SimpleNamespace(steps=1000),
        seed_checkpoints=lambda group: checkpoints,
        seed_parts=lambda group: [(0, [0, 1]), (1, [2])],
    )
    assert share_left(ex, Task("p", "fit-policy", ("group", 0))) == pytest.approx(0.6)
    assert share_left(ex, Task("p", "fit-policy", ("group", 1))) == 1.0  # no checkpoint yet
    state[0] = RESTART
    assert share_left(ex, Task("p", "fit-policy", ("group", 0))) == 1.0
    assert share_left(ex, Task("c", "collect", ("maze6",))) == 1.0


def test_a_resumed_fit_is_estimated_by_the_epochs_it_has_left():
    kept = [0]
    ex = SimpleNamespace(
        scale=SimpleNamespace(plan=lambda env: SimpleNamespace(epochs=20)),
        repr_epochs_done=lambda env, method, seed: kept[0],
    )
    fit = Task("f", "fit-repr", ("robot8", "sarl", 0))
    assert share_left(ex, fit) == 1.0
    kept[0] = 15
    assert share_left(ex, fit) == pytest.approx(0.25)


def test_the_process_group_of_a_stopped_command_is_its_own(tmp_path):
    """A stopped command runs in a group of its own, so stopping it never signals the runner."""
    out = tmp_path / "pgid"
    script = f"import os; open({str(out)!r}, 'w').write(str(os.getpgid(0)))"
    assert cost.run_measured([sys.executable, "-c", script], stop_at=time.time() + 60).code == 0
    assert int(out.read_text()) != os.getpgid(0)


def scale_chains(name: str, tmp_path: Path):
    """A scale's experiment over an empty work folder, and its chains by name."""
    from sarl_cli.experiments.chains import build_chains
    from sarl_cli.experiments.experiment import Experiment
    from sarl_cli.experiments.scale import load_scale
    from sarl_cli.experiments.tasks import Execution, build_tasks

    run = Experiment(load_scale(name), tmp_path, tmp_path / "figures")
    return run, {c.name: c for c in build_chains(run, build_tasks(run, Execution()))}


def test_the_model_counts_agent_steps_where_an_action_repeats_and_the_evaluations(tmp_path):
    """DMC's budgets count env steps and render once per agent step: cartpole's 100k env
    steps at action repeat 8 cost what 12.5k agent steps do, and its 10 evaluations of 10
    episodes of 1000 env steps as many again."""
    from sarl_cli.experiments.estimates import START_SECONDS, STEPS_PER_SECOND, modelled_seconds

    run, chains = scale_chains("dmc", tmp_path)
    (task, *_) = chains["cartpole_swingup-oracle-s0"].policy_tasks
    seeds = len(dict(run.seed_parts(task.target[0]))[0])
    expected = START_SECONDS + seeds * (100_000 + 10 * 10 * 1000) / 8 / STEPS_PER_SECOND["other"]
    assert modelled_seconds(run, task) == pytest.approx(expected)


def test_the_model_prices_frames_that_never_repeat_and_a_chain_beside_it(tmp_path):
    """A robot fit costs more per transition than a maze fit of the method (every frame is
    encoded at every step), and every modelled task is slower with another chain beside it:
    robot8's sarl fit, modelled for --jobs 2, is the 2.5 hours it took beside one (not the half
    hour of an idle maze rate)."""
    from sarl_cli.experiments.estimates import (
        FIT_SECONDS,
        JOBS_SLOWDOWN,
        START_SECONDS,
        modelled_seconds,
    )

    run, chains = scale_chains("robot", tmp_path)
    fit = next(t for t in chains["robot8-sarl-s0"].tasks if t.kind == "fit-repr")
    maze_rate = START_SECONDS + 20_000 * 20 * FIT_SECONDS["sarl"]
    assert modelled_seconds(run, fit) > 1.5 * maze_rate
    policy = chains["robot8-sarl-s0"].policy_tasks[0]
    for task in (fit, policy):
        alone, beside = modelled_seconds(run, task), modelled_seconds(run, task, jobs=2)
        assert beside == pytest.approx(JOBS_SLOWDOWN[task.kind] * alone) and beside > alone
    assert 2 * 3600 < modelled_seconds(run, fit, jobs=2) < 3 * 3600


def test_a_cpus_records_rescale_the_model_for_tasks_it_has_not_recorded(tmp_path):
    """With robot3's mdp-h chains recorded at a third of the model's fit time, robot8's sarl
    fit is estimated at the model's time times that third (robot3's factor, the robot family's
    only one); once a robot8 fit is recorded, robot8's own factor counts. Reference fits,
    plans, other env families and algorithms keep the model, recorded keys their records, and
    other CPUs' records rescale nothing."""
    from sarl_cli.experiments.chains import task_target
    from sarl_cli.experiments.estimates import (
        MODEL,
        RECORDED,
        SCALED,
        cpu_history,
        estimate,
        modelled_seconds,
        task_estimate,
    )

    run, chains = scale_chains("robot", tmp_path)

    def record(name: str, share: dict[str, float]) -> dict:
        """A record of the chain whose tasks took ``share[kind]`` of the model's time."""
        commands = []
        for task in chains[name].tasks:
            out, which = task_target(run, task)
            line = f"sarl {task.kind} --out {out.relative_to(run.work)}"
            line += f" --seed-list {which}" if which else ""
            wall = share.get(task.kind, 1.0) * modelled_seconds(run, task, jobs=2)
            commands.append({"command": line, "wall_s": wall, "cpu": "this CPU"})
        return {"chain": name, "commands": commands}

    def history_of(records):
        return cpu_history(run, list(chains.values()), records, "this CPU", jobs=2)

    def task(chain: str, kind: str) -> Task:
        return next(t for t in chains[chain].tasks if t.kind == kind)

    records = [
        record(f"robot3-mdp-h-s{s}", {"fit-repr": x, "fit-policy": 0.8})
        for s, x in enumerate([0.30, 0.35, 0.40])
    ]
    records.append(record("robot3-random-s0", {"fit-repr": 0.1, "fit-policy": 0.6}))
    history = history_of(records)
    assert history.env_factors[("fit-repr", "robot3")] == pytest.approx(0.35)  # not random's
    assert history.env_factors[("fit-policy", "robot3 dqn")] == pytest.approx(0.8)  # 1 at 0.6
    assert history.family_factors == pytest.approx(
        {("collect", "robot"): 1.0, ("fit-repr", "robot"): 0.35, ("fit-policy", "robot dqn"): 0.8}
    )
    td3 = next(t for t in chains["robot8-sarl-s0"].policy_tasks if t.target[0].algo == "td3")
    assert task_estimate(run, td3, history, jobs=2)[1] == MODEL  # no TD3 group recorded
    fit = task("robot8-sarl-s0", "fit-repr")
    minutes, basis = task_estimate(run, fit, history, jobs=2)
    assert basis == SCALED
    assert minutes * 60 == pytest.approx(0.35 * modelled_seconds(run, fit, jobs=2))
    chain = chains["robot8-sarl-s0"]  # its plan keeps the model
    assert estimate(run, chain, list(chain.tasks), history, 2).basis == f"{SCALED} and {MODEL}"
    assert task_estimate(run, task("robot8-oracle-s0", "fit-repr"), history, jobs=2)[1] == MODEL
    plan = next(t for t in chain.policy_tasks if t.target[0].algo == "plan")
    assert task_estimate(run, plan, history, jobs=2)[1] == MODEL
    mine = task("robot3-mdp-h-s0", "fit-repr")
    assert task_estimate(run, mine, history, jobs=2) == pytest.approx(
        (history.seconds[("fit-repr", "robot3", "mdp-h")] / 60, RECORDED)
    )
    maze, maze_chains = scale_chains("decisive", tmp_path)
    maze_chain = next(iter(maze_chains.values()))
    maze_fit = next(t for t in maze_chain.tasks if t.kind == "fit-repr")
    assert task_estimate(maze, maze_fit, history, jobs=2)[1] == MODEL

    # robot8's own fit, recorded at half the model's time, now prices robot8's fits
    history = history_of([*records, record("robot8-mdp-h-s0", {"fit-repr": 0.5})])
    assert task_estimate(run, fit, history, jobs=2)[0] * 60 == pytest.approx(
        0.5 * modelled_seconds(run, fit, jobs=2)
    )
    assert history.family_factors[("fit-repr", "robot")] == pytest.approx((0.35 + 0.5) / 2)
    elsewhere = cpu_history(run, list(chains.values()), records, "another CPU", jobs=2)
    assert elsewhere.env_factors == elsewhere.family_factors == {}
    assert task_estimate(run, fit, elsewhere, jobs=2)[1] == MODEL
