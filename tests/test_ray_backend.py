"""`sarl fit-policy --backend ray` against a real Ray instance started on 127.0.0.1."""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sarl_cli.cli import app

# Before Ray is imported: keep every Ray address on loopback (Ray otherwise swaps 127.0.0.1 for
# the machine's interface address), and give the test cluster its own auth token.
os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
os.environ.setdefault("RAY_AUTH_TOKEN", secrets.token_hex(32))
ray = pytest.importorskip("ray")
RAY = shutil.which("ray") or str(Path(sys.executable).parent / "ray")


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="module")
def ray_address(tmp_path_factory):
    """A Ray head of our own (``ray start --block`` in its own process group), stopped by
    killing that group, so a Ray cluster the user runs on this machine is left alone."""
    port = _free_port()
    temp = tmp_path_factory.mktemp("ray")
    start = [
        RAY,
        "start",
        "--head",
        "--block",
        "--node-ip-address",
        "127.0.0.1",
        "--port",
        str(port),
        "--num-cpus",
        "2",
        "--include-dashboard",
        "false",
        "--disable-usage-stats",
        "--temp-dir",
        str(temp),
    ]
    head = subprocess.Popen(
        start, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 180
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                if head.poll() is not None or time.monotonic() > deadline:
                    pytest.fail("the Ray head did not start")
                time.sleep(0.5)
        yield f"127.0.0.1:{port}"
    finally:
        if ray.is_initialized():
            ray.shutdown()
        # a throwaway head: a graceful stop took 33 s (SIGTERM never ended it within 5 s),
        # the group's SIGKILL takes none
        os.killpg(head.pid, signal.SIGKILL)
        head.wait()


def fit_policy_on_ray(repr_path, address: str, out, *extra: str):
    """`sarl fit-policy --algo dqn --backend ray` through the CLI."""
    args = [
        "fit-policy",
        "--algo",
        "dqn",
        "--repr",
        str(repr_path),
        "--backend",
        "ray",
        "--address",
        address,
        "--out",
        str(out),
        "--device",
        "cpu",
        *extra,
    ]
    return CliRunner().invoke(app, args)


@pytest.mark.slow  # starts a Ray head: the opt-in backend, run on purpose
def test_seeds_run_as_ray_tasks_into_the_run_folder(ray_address, tiny_policy_setup, tmp_path):
    out = tmp_path / "run"
    result = fit_policy_on_ray(
        tiny_policy_setup["mdp-h"],
        ray_address,
        out,
        "--steps",
        "300",
        "--set",
        "start_steps=100",
        "--eval-every",
        "150",
        "--seeds",
        "2",
    )
    assert result.exit_code == 0, result.output
    for seed in (0, 1):
        folder = out / f"seed-{seed}"
        assert {p.name for p in folder.iterdir()} >= {
            "checkpoint.pt",
            "checkpoint.pt.json",
            "episodes.jsonl",
            "evals.jsonl",
        }
        assert len((folder / "evals.jsonl").read_text().splitlines()) == 2
    assert ray.is_initialized() and ray.get_runtime_context().gcs_address.endswith(
        ray_address.split(":")[1]
    )


def test_ray_seeds_report_progress_while_they_run(
    ray_address, tiny_policy_setup, tmp_path, recorder
):
    from sarl_cli.policy import stage
    from sarl_cli.policy.config import PolicyConfig

    config = PolicyConfig(algo="dqn", steps=300, start_steps=100, eval_every=150)
    stage.fit_policies(
        config,
        [0],
        tiny_policy_setup["mdp-h"],
        out=tmp_path / "run",
        backend="ray",
        address=ray_address,
        progress=recorder,
    )
    assert sum(recorder.calls["advance"]) == 300 and set(recorder.calls["advance"]) == {100}
    assert [line.split()[:4] for line in recorder.calls["log"]] == [
        ["seed", "0", "step", "150"],
        ["seed", "0", "step", "300"],
    ]


def test_unreachable_cluster_is_one_line(tiny_policy_setup, tmp_path):
    if ray.is_initialized():
        ray.shutdown()
    address = f"127.0.0.1:{_free_port()}"
    result = fit_policy_on_ray(
        tiny_policy_setup["mdp-h"], address, tmp_path / "o", "--steps", "100"
    )
    assert result.exit_code != 0 and "Traceback" not in result.output
    assert "cannot connect to Ray" in result.output, result.output


@pytest.mark.slow
def test_a_scale_runs_as_ray_chains_and_a_rerun_runs_nothing(ray_address, tmp_path):
    """`sarl reproduce --backend ray`: the datasets, then every chain a Ray task whose record
    comes back to the driver, which writes it; the rerun finds every chain recorded."""
    from test_reproduce import tiny_scale

    args = ["reproduce", "--scale", str(tiny_scale(tmp_path)), "--backend", "ray"]
    args += ["--address", ray_address, "--work", str(tmp_path / "w"), "--device", "cpu"]
    first = CliRunner().invoke(app, [*args, "--workers", "1"])
    assert first.exit_code == 0, first.output
    assert "4 chains ran and were recorded" in first.output
    assert len(list((tmp_path / "w" / "records" / "tiny" / "chains").iterdir())) == 4
    assert "| maze6-td3-sarl | 1 |" in (tmp_path / "w" / "RESULTS.md").read_text()
    again = CliRunner().invoke(app, [*args, "--workers", "1"])
    assert again.exit_code == 0 and "4 of 4 chains are recorded; 0 to run" in again.output


def test_a_reproduction_on_an_unreachable_cluster_is_one_line(tmp_path):
    """`sarl reproduce --backend ray` on an address where nothing listens fails in seconds,
    in one line, before any chain runs."""
    from test_reproduce import tiny_scale

    args = ["reproduce", "--scale", str(tiny_scale(tmp_path)), "--backend", "ray"]
    args += ["--address", f"127.0.0.1:{_free_port()}", "--work", str(tmp_path / "w")]
    result = CliRunner().invoke(app, [*args, "--device", "cpu"])
    assert result.exit_code != 0 and "Traceback" not in result.output
    assert "cannot connect to Ray at 127.0.0.1:" in result.output, result.output
    assert not (tmp_path / "w" / "runs").exists()
