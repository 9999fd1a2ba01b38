"""Fault injection: what every failure leaves behind (the README's "Guarantees").

Modelled on SQLite's I/O-error and crash tests:

- every open-for-writing of a command is counted in a clean run, then the command is rerun
  once per count with ``OSError(ENOSPC)`` or ``PermissionError`` from that open on (a disk
  that fills up, a folder that turns read-only): one line, non-zero exit, no temporaries,
  inputs byte-identical, and no output published (an output being replaced is kept);
- subprocesses are killed with SIGKILL at random points: whatever remains under the real
  name reads back as complete and valid, and a killed policy run resumes to exactly the logs
  of an uninterrupted one;
- each stored attribute, array header and checkpoint metadata key is corrupted in turn;
- every option is called with out-of-domain values from a table.
"""

from __future__ import annotations

import builtins
import errno
import hashlib
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from sarl_cli.checkpoint import REQUIRED_METADATA, CheckpointError, load_checkpoint
from sarl_cli.cli import app
from sarl_cli.data import load_dataset, read_metadata
from sarl_cli.data.schema import ATTR_CHECKS, field_layout
from sarl_cli.errors import DatasetError
from sarl_cli.repr import stage as repr_stage
from sarl_cli.repr.api import load_representation

runner = CliRunner()
MAZE = ["--env", "sarl/Maze-v0", "--env-kwarg", "size=3"]


# --- helpers -------------------------------------------------------------------------------


def invoke(args: list[str]):
    return runner.invoke(app, [str(a) for a in args])


def assert_one_line_error(result, fragment: str = "") -> str:
    assert result.exit_code != 0, result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    # Off a terminal a stage prints one progress line per epoch or evaluation, each ending in
    # its clock ("[elapsed ..., left ...]"); the failure itself must be one line.
    lines = [line for line in result.output.splitlines() if line.strip()]
    lines = [line for line in lines if not line.rstrip().endswith("]") or "[elapsed " not in line]
    assert len(lines) == 1 and fragment in lines[0], result.output
    return lines[0]


def digest(root: Path) -> dict[str, str]:
    """Every file under ``root`` (or ``root`` itself) -> its SHA-256: a byte-exact snapshot."""
    root = Path(root)
    files = [root] if root.is_file() else sorted(p for p in root.rglob("*") if p.is_file())
    return {
        str(p.relative_to(root.parent)): hashlib.sha256(p.read_bytes()).hexdigest() for p in files
    }


def leftovers(root: Path) -> list[str]:
    """Temporaries of atomic writes, folders set aside by --force, and write probes."""
    marks = (".tmp-", ".old-", ".sarl-write-test-")
    return sorted(str(p) for p in Path(root).rglob(".*") if any(m in p.name for m in marks))


class WriteFaults:
    """Replaces ``open`` and counts opens for writing; from the ``fail_at``-th on (or only at
    it, when not ``persistent``), or for paths that ``matches`` accepts, raises ``error``."""

    def __init__(
        self, error: int, fail_at: int | None = None, persistent: bool = True, matches=None
    ) -> None:
        self.error, self.fail_at, self.persistent, self.matches = (
            error,
            fail_at,
            persistent,
            matches,
        )
        self.count = 0
        self._lock = threading.Lock()  # collect writes chunks from threads
        self._open = builtins.open

    def __call__(self, file, mode="r", *args, **kwargs):
        if any(flag in mode for flag in "wax+"):
            with self._lock:
                self.count += 1
                n = self.count
            hit = self.fail_at is not None and (
                n == self.fail_at or (self.persistent and n > self.fail_at)
            )
            if hit or (self.matches is not None and self.matches(str(file))):
                raise OSError(self.error, os.strerror(self.error), str(file))
        return self._open(file, mode, *args, **kwargs)

    def install(self, monkeypatch) -> WriteFaults:
        monkeypatch.setattr(builtins, "open", self)
        monkeypatch.setattr(io, "open", self)  # pathlib.Path.open goes through io.open
        return self


# --- a workspace of small artifacts, built once and copied per test -------------------------


#: The arguments of a small policy run on the workspace's representation (+ --repr, --out).
POLICY = "fit-policy --algo dqn --steps 300 --set eval_every=100 --set start_steps=50"


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("faults")
    steps = [
        f"collect {' '.join(MAZE)} --samples 300 --out {root}/d.zarr",
        f"fit-repr --method mdp-h --data {root}/d.zarr --epochs 1 --out {root}/r.pt",
        f"{POLICY} --repr {root}/r.pt --out {root}/pol",
    ]
    for args in steps:
        result = invoke(args.split())
        assert result.exit_code == 0, result.output
    return root


@pytest.fixture
def ws(built, tmp_path):
    """A private copy of the workspace: d.zarr, r.pt (+ sidecar), pol/seed-0."""
    target = tmp_path / "ws"
    shutil.copytree(built, target)
    return target


INPUTS = ("d.zarr", "r.pt", "r.pt.json", "pol")

#: command -> (arguments, with {ws} for the workspace; the output it writes; arguments that
#: change that output, None where no option does)
COMMANDS = {
    "collect": (
        f"collect {' '.join(MAZE)} --samples 300 --out {{ws}}/new.zarr",
        "new.zarr",
        ["--seed", "1"],
    ),
    "fit-repr": (
        "fit-repr --method mdp-h --data {ws}/d.zarr --epochs 1 --out {ws}/new.pt",
        "new.pt",
        ["--seed", "1"],
    ),
    "fit-policy": (
        f"{POLICY} --set checkpoint_every=100 --repr {{ws}}/r.pt --out {{ws}}/runs",
        "runs",
        ["--set", "lr=0.001"],
    ),
    "plot-pca": ("plot pca {ws}/r.pt --out {ws}/figs", "figs", ["--max-points", "100"]),
    "plot-curves": ("plot curves {ws}/pol --out {ws}/figs", "figs", None),
}


def command_args(name: str, ws: Path, extra: list[str] = ()) -> list[str]:
    return COMMANDS[name][0].format(ws=ws).split() + list(extra)


def snapshot(ws: Path) -> dict[str, str]:
    return {k: v for name in INPUTS for k, v in digest(ws / name).items()}


# --- injected write failures ----------------------------------------------------------------


def count_writes(name: str, ws: Path, monkeypatch, extra=()) -> int:
    with monkeypatch.context() as patch:
        counter = WriteFaults(errno.ENOSPC).install(patch)
        result = invoke(command_args(name, ws, extra))
    assert result.exit_code == 0, result.output
    return counter.count


def fail_points(n_writes: int, exhaustive: bool, seed: int) -> list[int]:
    """Every write (``pytest -m slow``), or the first, the last and one seeded other."""
    if exhaustive or n_writes <= 3:
        return list(range(1, n_writes + 1))
    others = np.random.default_rng(seed).choice(np.arange(2, n_writes), 1, replace=False)
    return sorted({1, n_writes, *map(int, others)})


#: The commands whose failures under --force the default run leaves to ``-m slow``: the
#: others take the same replacement path (atomic.py's) in a fraction of the time.
SLOW_REPLACEMENTS = {"fit-policy", "plot-pca"}


def write_failure_cases():
    """Each command with a full disk, with a full disk while --force replaces its output,
    and (under ``-m slow``: the same one-line path as a full disk) without permission."""
    kinds = [
        ("disk-full", errno.ENOSPC, False),
        ("disk-full-during-force", errno.ENOSPC, True),
        ("permission", errno.EACCES, False),
    ]
    for kind, error, replacing in kinds:
        for name in COMMANDS:
            slow = error == errno.EACCES or (replacing and name in SLOW_REPLACEMENTS)
            marks = [pytest.mark.slow] if slow else []
            yield pytest.param(name, error, replacing, marks=marks, id=f"{kind}-{name}")


@pytest.mark.parametrize("name, error, replacing", list(write_failure_cases()))
@pytest.mark.parametrize(
    "exhaustive", [False, pytest.param(True, marks=pytest.mark.slow)], ids=["sampled", "every"]
)
def test_every_write_failure_is_one_line_and_loses_nothing(
    name, error, replacing, exhaustive, built, tmp_path, monkeypatch
):
    monkeypatch.setattr(repr_stage, "recovery_folders", lambda: [])  # persistent faults
    _, output, changed = COMMANDS[name]
    if replacing and changed is None:
        pytest.skip("no option changes this figure's content, so a replacement is invisible")
    extra = changed + ["--force"] if replacing else []
    clean = tmp_path / "clean"
    shutil.copytree(built, clean)
    if replacing:  # the output that --force would replace
        assert invoke(command_args(name, clean)).exit_code == 0
    n_writes = count_writes(name, clean, monkeypatch, extra)
    assert n_writes >= 2
    for fail_at in fail_points(n_writes, exhaustive, seed=n_writes):
        ws = tmp_path / f"run-{fail_at}"
        shutil.copytree(built, ws)
        if replacing:
            assert invoke(command_args(name, ws)).exit_code == 0
        inputs, before = snapshot(ws), digest(ws / output) if replacing else {}
        with monkeypatch.context() as patch:
            WriteFaults(error, fail_at).install(patch)
            result = invoke(command_args(name, ws, extra))
        line = assert_one_line_error(result, os.strerror(error))
        assert snapshot(ws) == inputs, f"write {fail_at}: {line}"
        assert leftovers(ws) == [], f"write {fail_at}: {line}"
        if replacing:
            assert digest(ws / output) == before, f"write {fail_at}: {line}"
        elif name == "fit-policy":
            assert_resumes_to(ws, clean, name)
        elif (ws / output).is_dir() and not output.endswith(".zarr"):
            assert list((ws / output).iterdir()) == []  # the folder, created and test-written
        else:
            assert not (ws / output).exists() and not (ws / f"{output}.json").exists()
        shutil.rmtree(ws)


def assert_resumes_to(ws: Path, clean: Path, name: str) -> None:
    """A policy run stopped by a write failure resumes to exactly the uninterrupted logs."""
    for checkpoint in (ws / "runs").glob("seed-*/checkpoint.pt"):
        load_checkpoint(checkpoint, "policy")
    result = invoke(command_args(name, ws, ["--resume"]))
    assert result.exit_code == 0, result.output
    for log in ("episodes.jsonl", "evals.jsonl"):
        ours = (ws / "runs" / "seed-0" / log).read_text()
        assert ours == (clean / "runs" / "seed-0" / log).read_text()


def test_a_failed_save_after_training_keeps_the_weights(ws, tmp_path, monkeypatch):
    rescue = tmp_path / "rescue"
    rescue.mkdir()
    monkeypatch.setattr(repr_stage, "recovery_folders", lambda: [tmp_path / "nowhere", rescue])
    with monkeypatch.context() as patch:
        WriteFaults(errno.ENOSPC, matches=lambda p: ".new.pt.tmp-" in p).install(patch)
        patch.setattr(Path, "mkdir", _refuse_nowhere(Path.mkdir))
        result = invoke(command_args("fit-repr", ws))
    line = assert_one_line_error(result, "No space left on device")
    saved = list(rescue.glob("sarl-recovered-*-new.pt"))
    assert len(saved) == 1 and str(saved[0]) in line
    rep = load_representation(saved[0])
    assert rep.method == "mdp-h" and rep.metadata["metrics"]
    assert not (ws / "new.pt").exists() and leftovers(ws) == []


def _refuse_nowhere(mkdir):
    def patched(self, *args, **kwargs):
        if self.name == "nowhere":
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
        return mkdir(self, *args, **kwargs)

    return patched


def test_a_forced_policy_run_that_fails_restores_the_old_seeds(ws, monkeypatch):
    before = digest(ws / "pol")
    args = f"{POLICY} --repr {ws}/r.pt --out {ws}/pol --force --set lr=0.001".split()
    with monkeypatch.context() as patch:
        WriteFaults(errno.ENOSPC, matches=lambda p: p.endswith("episodes.jsonl")).install(patch)
        result = invoke(args)
    assert_one_line_error(result, "No space left on device")
    assert digest(ws / "pol") == before and leftovers(ws) == []
    assert invoke(args).exit_code == 0  # and without the fault, it replaces them
    assert digest(ws / "pol") != before and leftovers(ws) == []


# --- --force replaces only what the command writes -------------------------------------------


FORCE_CASES = [
    # (command, the --out it is given, what the refusal says)
    ("fit-repr", "d.zarr", "input"),
    ("fit-repr", "foreign", "not a sarl representation checkpoint"),
    ("fit-repr", "notes.txt", "not a sarl representation checkpoint"),
    ("fit-repr", ".", "names a folder"),
    ("fit-repr", "d.zarr/obs", "input"),
    ("collect", "r.pt", "not a sarl dataset store"),
    ("collect", "foreign", "not a sarl dataset store"),
    ("collect", "notes.txt", "not a sarl dataset store"),
    ("collect", "link", "symbolic link"),
    ("fit-policy", "foreign", "not a policy run folder"),
    ("fit-policy", ".", "input"),
    ("plot-pca", "d.zarr", "input"),
]
#: the dataset a plot reads is the checkpoint's recorded one unless --data names the copy
FORCE_EXTRA = {"plot-pca": ["--data", "d.zarr"]}


@pytest.mark.parametrize("name, out, fragment", FORCE_CASES)
def test_force_refuses_inputs_and_foreign_paths(name, out, fragment, ws, monkeypatch):
    monkeypatch.chdir(ws)
    (ws / "foreign" / "sub").mkdir(parents=True)
    (ws / "foreign" / "sub" / "important.txt").write_text("keep me")
    (ws / "notes.txt").write_text("keep me too")
    (ws / "link").symlink_to(ws / "d.zarr")
    args = command_args(name, ws, FORCE_EXTRA.get(name, []))
    args[args.index("--out") + 1] = out
    before = digest(ws)
    assert_one_line_error(invoke([*args, "--force"]), fragment)
    assert digest(ws) == before and leftovers(ws) == []


def test_force_replaces_its_own_kind(ws):
    for name in ("collect", "fit-repr", "plot-pca"):
        assert invoke(command_args(name, ws)).exit_code == 0
        before = digest(ws / COMMANDS[name][1])
        result = invoke(command_args(name, ws, [*COMMANDS[name][2], "--force"]))
        assert result.exit_code == 0, result.output
        assert digest(ws / COMMANDS[name][1]) != before
    assert leftovers(ws) == []


# --- kills at random points --------------------------------------------------------------------


def run_cli(args: list, timeout: float = 120) -> None:
    subprocess.run(
        [sys.executable, "-m", "sarl_cli", *map(str, args)],
        check=True,
        capture_output=True,
        timeout=timeout,
    )


def wait_for(marker, process=None, timeout: float = 60) -> float:
    """Seconds until ``marker()`` holds (the command's work has begun), polling every 5 ms."""
    started = time.perf_counter()
    while not marker():
        if process is not None and process.poll() is not None:
            break
        assert time.perf_counter() - started < timeout, "the marker never appeared"
        time.sleep(0.005)
    return time.perf_counter() - started


def work_seconds(args: list, marker) -> float:
    """How long a clean run works after ``marker`` first holds."""
    process = subprocess.Popen(
        [sys.executable, "-m", "sarl_cli", *map(str, args)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    wait_for(marker, process)
    started = time.perf_counter()
    assert process.wait(timeout=120) == 0
    return time.perf_counter() - started


def kill_during(args: list, marker, delay: float) -> None:
    """SIGKILL a run ``delay`` seconds after ``marker`` holds: no cleanup code runs."""
    process = subprocess.Popen(
        [sys.executable, "-m", "sarl_cli", *map(str, args)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    wait_for(marker, process)
    time.sleep(delay)
    process.send_signal(signal.SIGKILL)
    process.wait()


def kill_delays(work: float, seed: int, count: int) -> list[float]:
    """Random moments of a run's work, seeded so a failure can be replayed."""
    return sorted(np.random.default_rng(seed).uniform(0.0, 1.0, count) * work)


def test_killed_collect_never_leaves_a_store_that_reads_as_complete(ws):
    args = ["collect", *MAZE, "--samples", "20000", "--out", ws / "k.zarr", "--seed", "3"]

    def writing():
        return any(ws.glob(".k.zarr.tmp-*"))

    work = work_seconds(args, writing)
    for k, delay in enumerate(kill_delays(work, seed=0, count=3)):
        kill_during([*args, "--force", "--seed", str(4 + k)], writing, delay)  # replace it
        store = ws / "k.zarr"
        if not store.exists():  # killed between moving the old store aside and the rename
            (store,) = ws.glob(".k.zarr.old-*")
        assert load_dataset(store).meta["seed"] in range(3, 5 + k)  # complete and verified
        for partial in ws.glob(".k.zarr.tmp-*"):
            with pytest.raises(DatasetError):
                read_metadata(partial)


# about 17 s: by default, a SIGKILL meets atomic_output in the killed collect above (under --force)
# and the checkpoint writer in the killed policy runs below
@pytest.mark.slow
def test_killed_fit_repr_leaves_no_or_a_complete_checkpoint(ws):
    args = f"fit-repr --method mdp-h --data {ws}/d.zarr --epochs 2 --out {ws}/k.pt".split()
    inputs = snapshot(ws)
    work = work_seconds(args, lambda: True)  # no marker before the save: the whole run
    for k, delay in enumerate(kill_delays(work, seed=1, count=1)):
        kill_during([*args, "--force", "--seed", str(k + 1)], lambda: True, delay)
        load_representation(ws / "k.pt")  # the old or the new one, never a partial one
    assert snapshot(ws) == inputs


def test_killed_policy_runs_resume_to_the_uninterrupted_logs(ws):
    def args(out):
        return [
            "fit-policy",
            "--algo",
            "dqn",
            "--repr",
            ws / "r.pt",
            "--steps",
            "600",
            "--set",
            "eval_every=200",
            "--set",
            "checkpoint_every=200",
            "--out",
            out,
        ]

    work = work_seconds(args(ws / "full"), lambda: (ws / "full" / "seed-0").exists())
    for k, delay in enumerate(kill_delays(work, seed=2, count=1)):
        out = ws / f"cut-{k}"
        kill_during(args(out), lambda out=out: (out / "seed-0").exists(), delay)
        for checkpoint in out.glob("seed-*/checkpoint.pt"):
            load_checkpoint(checkpoint, "policy")
        run_cli([*args(out), "--resume"])
        for log in ("episodes.jsonl", "evals.jsonl"):
            cut = (out / "seed-0" / log).read_text()
            assert cut == (ws / "full" / "seed-0" / log).read_text()


@pytest.mark.slow  # three runs of two seeds in worker processes: about 30 s alone, 80 s loaded
def test_a_policy_run_stopped_at_its_deadline_resumes_to_the_uninterrupted_logs(ws):
    """What a budgeted reproduction does to a chain longer than its job: the policy command
    and its worker processes get a Ctrl-C at the deadline once a checkpoint is written, and
    a later ``--resume`` ends where an uninterrupted run ends, seed for seed."""
    from sarl_cli.experiments.cost import Deadline, run_measured

    def args(out):
        policy = ["fit-policy", "--algo", "dqn", "--repr", ws / "r.pt", "--steps", "1200"]
        every = ["--set", "eval_every=200", "--set", "checkpoint_every=200"]
        return [*policy, *every, "--seeds", "2", "--workers", "2", "--out", out]

    run_cli(args(ws / "full"))
    cut, ran = ws / "cut", []
    argv = [sys.executable, "-m", "sarl_cli", *map(str, args(cut))]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    thread = threading.Thread(
        target=lambda: ran.append(run_measured(argv, time.time() + 600, **quiet))
    )
    thread.start()
    wait_for(lambda: (cut / "seed-0" / "checkpoint.pt.json").exists())
    Deadline.stop_all()  # the deadline, now
    thread.join(timeout=120)
    assert ran and ran[0].stopped
    sidecars = [cut / f"seed-{k}" / "checkpoint.pt.json" for k in range(2)]
    progress = [json.loads(p.read_text())["progress"] for p in sidecars if p.exists()]
    assert not all(p["complete"] for p in progress) or len(progress) < 2  # it stopped short
    run_cli([*args(cut), "--resume"])
    for seed in range(2):
        for log in ("episodes.jsonl", "evals.jsonl"):
            mine = (cut / f"seed-{seed}" / log).read_text()
            assert mine == (ws / "full" / f"seed-{seed}" / log).read_text()


# --- corrupt stored attributes, array headers and checkpoint metadata ------------------------


def edit_attrs(store: Path, **changes) -> None:
    meta_path = store / "zarr.json"
    meta = json.loads(meta_path.read_text())
    meta["attributes"].update(changes)
    meta_path.write_text(json.dumps(meta))


#: attribute -> a value of the wrong type or out of its domain
BAD_ATTRS = {
    "env_id": 7,
    "env_kwargs": "size=3",
    "max_episode_steps": 0,
    "seed": -1,
    "n_envs": "32",
    "policy": None,
    "n_transitions": "abc",
    "n_episodes": 0,
    "n_actions": 1,
    "action_space": {"type": "box", "low": [0.0], "high": [0.0]},
    "obs_shape": [50, 50],
    "state_dim": 2.5,
    "wrappers": [{"class": "NoColon", "kwargs": {}}],
    "pixels": "yes",
    "obs_size": [48],
    "state_source": "oracle",
    "frame_stack": 0,
    "action_repeat": 0,
    "fingerprint": "md5:0",
}


def test_bad_attrs_cover_every_checked_attribute():
    assert set(BAD_ATTRS) == set(ATTR_CHECKS)


@pytest.mark.parametrize("name", sorted(BAD_ATTRS))
def test_each_attribute_out_of_its_domain_is_one_line(name, ws):
    edit_attrs(ws / "d.zarr", **{name: BAD_ATTRS[name]})
    with pytest.raises(DatasetError, match=f"attribute '{name}'"):
        load_dataset(ws / "d.zarr")
    assert_one_line_error(invoke(["info", ws / "d.zarr"]), name)


@pytest.mark.parametrize(
    "changes",
    [
        {"n_actions": 2},
        {"n_actions": 9},
        {"seed": 1},
        {"env_kwargs": {"size": 4}},
        {"n_transitions": 301},
        {"obs_shape": [48, 48, 3]},
        {"wrappers": [{"class": "minigrid.wrappers:ImgObsWrapper", "kwargs": {}}]},
        {"pixels": True},
        {"obs_size": [48, 48]},
        {"state_source": "none"},
        {"max_episode_steps": None},
        {"frame_stack": 2},
    ],
)
def test_in_domain_edits_break_the_fingerprint(changes, ws):
    edit_attrs(ws / "d.zarr", **changes)
    result = invoke(["fit-repr", "--data", ws / "d.zarr", "--epochs", "1", "--out", ws / "x.pt"])
    assert_one_line_error(result, "corrupt")
    assert not (ws / "x.pt").exists()


@pytest.mark.parametrize("field", list(field_layout((50, 50, 3), 2)))
@pytest.mark.parametrize("junk", ["{not json", '{"zarr_format": 3}', ""])
def test_each_damaged_array_header_is_one_line(field, junk, ws):
    (ws / "d.zarr" / field / "zarr.json").write_text(junk)
    with pytest.raises(DatasetError, match="corrupt"):
        load_dataset(ws / "d.zarr")


def test_a_damaged_group_header_is_one_line(ws):
    (ws / "d.zarr" / "zarr.json").write_text("{not json")
    assert_one_line_error(invoke(["info", ws / "d.zarr"]), "d.zarr")


def drop_key(path: Path, dotted: str) -> None:
    payload = torch.load(path, weights_only=True)
    node = payload["metadata"]
    *parents, last = dotted.split(".")
    for key in parents:
        node = node[key]
    del node[last]
    torch.save(payload, path)


@pytest.mark.parametrize(
    "kind, key",
    [(kind, key) for kind, keys in REQUIRED_METADATA.items() for key in keys],
)
def test_each_missing_checkpoint_metadata_key_is_refused(kind, key, ws):
    path = ws / ("r.pt" if kind == "representation" else "pol/seed-0/checkpoint.pt")
    drop_key(path, key)
    with pytest.raises(CheckpointError, match=key.replace(".", r"\.")):
        load_checkpoint(path, kind)


def test_missing_env_id_is_one_line_in_every_reader(ws):
    drop_key(ws / "r.pt", "env_id")
    assert_one_line_error(invoke(["plot", "pca", ws / "r.pt", "--out", ws / "f"]), "env_id")
    result = invoke(["fit-policy", "--algo", "dqn", "--repr", ws / "r.pt", "--out", ws / "p"])
    assert_one_line_error(result, "env_id")


def test_plot_curves_leaves_out_a_seed_whose_sidecar_is_not_sarls(ws):
    """Curves read each seed's metadata from its sidecar (what a records folder keeps), checked
    as the checkpoint's is: a sidecar that is not sarl's leaves its seed out with a note."""
    shutil.copytree(ws / "pol" / "seed-0", ws / "pol" / "seed-1")
    (ws / "pol" / "seed-0" / "checkpoint.pt.json").write_text('{"env_id": "sarl/Robot3-v0"}')
    result = invoke(["plot", "curves", ws / "pol", "--out", ws / "f"])
    assert result.exit_code == 0, result.output
    assert "seed-0 left out" in result.output and "not a sarl checkpoint's sidecar" in result.output
    note = json.loads((ws / "f" / "curves-Maze-v0.json").read_text())
    assert note["y"] == "steps per episode"  # the maze of the seed whose sidecar is sarl's


def test_a_code_running_pickle_is_one_line_without_warnings(ws):
    torch.save({"metadata": {"format": "sarl.checkpoint"}, "obj": object()}, ws / "evil.pt")
    result = invoke(["plot", "pca", ws / "evil.pt", "--out", ws / "f"])
    assert_one_line_error(result, "not a readable sarl checkpoint")


# --- out-of-domain options, from a table ------------------------------------------------------


BAD_OPTIONS = [
    ("collect", ["--seed", "-1"], "--seed must be >= 0"),
    ("collect", ["--samples", "0"], "--samples must be positive"),
    ("collect", ["--n-envs", "0"], "--n-envs must be positive"),
    ("collect", ["--samples", "1000000000"], "would take up to"),
    ("collect", ["--max-bytes", "10K"], "more than --max-bytes"),
    ("collect", ["--max-bytes", "lots"], "--max-bytes expects a size"),
    ("collect", ["--max-bytes", "-5G"], "positive size"),
    ("collect", ["--env-kwarg", "eta=abc"], "eta must be a finite number"),
    ("collect", ["--env-kwarg", "eta=NaN"], "eta must be a finite number"),
    ("collect", ["--env-kwarg", "r_reached=Infinity"], "r_reached must be a finite number"),
    ("collect", ["--env-kwarg", "goal=[1.7,2.2]"], "pair of integers"),
    ("collect", ["--env-kwarg", "size=2.5"], "must be an integer"),
    ("collect", ["--env-kwarg", "size=26"], "exceeds 25"),
    ("collect", ["--env-kwarg", "size=2000"], "exceeds 25"),
    ("collect", ["--env-kwarg", "n_actions=4.5"], "n_actions must be 4 or 8"),
    ("collect", ["--env-kwarg", "n_distractors=true"], "n_distractors must be an integer"),
    ("fit-repr", ["--seed", "-1"], "seed must be >= 0"),
    ("fit-repr", ["--lr", "nan"], "lr must be a finite number"),
    ("fit-repr", ["--epochs", "0"], "epochs must be positive"),
    ("fit-repr", ["--set", "hinge=-1"], "hinge must be >= 0"),
    ("fit-repr", ["--set", "w_reward=Infinity"], "w_reward must be a finite number"),
    ("fit-policy", ["--seed", "-1"], "--seed must be >= 0"),
    ("fit-policy", ["--seeds", "0"], "must be positive"),
    ("fit-policy", ["--set", "exploration_noise=-1"], "exploration_noise must be >= 0"),
    ("fit-policy", ["--set", "target_noise=NaN"], "target_noise must be a finite number"),
    ("fit-policy", ["--set", "start_steps=-5"], "start_steps must be >= 0"),
    ("fit-policy", ["--set", "seed=-2"], "seed must be >= 0"),
    ("fit-policy", ["--set", "gamma=2"], "gamma"),
    ("fit-policy", ["--steps", "0"], "steps must be positive"),
    ("fit-policy", ["--env-kwarg", "eta=abc"], "eta must be a finite number"),
    ("plot-pca", ["--max-points", "0"], "--max-points must be positive"),
    ("plot-pca", ["--components", "4"], "--components must be 2 or 3"),
]


@pytest.mark.parametrize(
    "name, args, fragment", BAD_OPTIONS, ids=[f"{n}{' '.join(a)}" for n, a, _ in BAD_OPTIONS]
)
def test_out_of_domain_options_are_one_line(name, args, fragment, ws):
    before = digest(ws)
    assert_one_line_error(invoke(command_args(name, ws, args)), fragment)
    assert digest(ws) == before and leftovers(ws) == []
    assert not (ws / COMMANDS[name][1]).exists()
