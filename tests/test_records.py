"""Records and chains: a budgeted run records each finished chain; the report and its figures
render again from the records alone, byte for byte; a recorded chain never runs again; a
report is never thinned without --force; and every committed report either renders again from
its committed records or says in its first lines that it cannot."""

from __future__ import annotations

import gzip
import json
import re
import shutil
from pathlib import Path

import pytest
from test_reproduce import TINY_SCALE
from typer.testing import CliRunner

from sarl_cli.checkpoint import file_sha256
from sarl_cli.cli import app
from sarl_cli.experiments.chains import build_chains, recorded_state
from sarl_cli.experiments.claims import committed_report
from sarl_cli.experiments.driver import RECORDED_LINE
from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.records import RecordStore, gzip_json
from sarl_cli.experiments.report_text import SNAPSHOT
from sarl_cli.experiments.scale import load_scale, scale_names
from sarl_cli.experiments.tasks import Execution, build_tasks
from sarl_cli.policy.config import settings_owned_by

ROOT = Path(__file__).resolve().parents[1]
TINY_CHAINS = ["maze6-mdp-h-s0", "maze6-oracle-s0", "maze6-random-s0", "maze6-sarl-s0"]


def invoke(*args: str):
    return CliRunner().invoke(app, ["reproduce", *args])


#: The tests of one budgeted run of the tiny scale (about a minute on 2 cores) run with
#: ``-m slow``; by default the committed reports' re-render from their records holds the
#: rendering path, and the budget and refusal tests below hold the driver's rules.
SLOW_RUN = pytest.mark.slow


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The tiny scale run once with a budget into a work folder, its report and records in
    another folder (about 50 s on 2 cores: nine subprocesses, each importing torch)."""
    root = tmp_path_factory.mktemp("recorded")
    scale = root / "tiny.toml"
    scale.write_text(TINY_SCALE)
    report = root / "out" / "RESULTS.md"
    args = ["--scale", str(scale), "--work", str(root / "work"), "--report", str(report)]
    result = invoke(*args, "--budget", "60", "--workers", "1", "--device", "cpu")
    assert result.exit_code == 0, result.output
    return root, scale, report, result.output


@SLOW_RUN
def test_a_budgeted_run_records_each_chain_with_what_made_it(recorded):
    root, _, report, output = recorded
    store = RecordStore(report.parent / "records" / "tiny")
    assert store.names() == TINY_CHAINS
    assert "0 of 4 chains are recorded; 4 to run" in output
    estimated = r"estimated [\d.]+ h of chains for the 4 chains \(their wall time, one at a time\)"
    assert re.search(estimated, output)
    line = r"recorded maze6-sarl-s0 \(\d this run, \d left, about [\d.]+ h of them\): "
    assert re.search(line + r"estimated [\d.]+ min \(model\), took [\d.]+ min", output)
    record = store.read("maze6-sarl-s0")
    checkpoint = root / "work" / "runs" / "repr" / "maze6-sarl-s0.pt"
    assert record["representation"]["sha256"] == file_sha256(checkpoint)
    assert record["representation"]["path"] == "runs/repr/maze6-sarl-s0.pt"  # no machine's path
    assert str(root) not in json.dumps(record)
    assert record["dataset"]["fingerprint"].startswith("sha256:")
    assert record["precision"] == "fp32" or record["precision"] == "bf16"
    kinds = [c["command"].split()[1] for c in record["commands"]]
    assert kinds == ["collect", "fit-repr", "fit-policy", "fit-policy"]  # TD3 and the plan
    assert all(c["cpu_s"] is not None and c["cpu"] for c in record["commands"])
    seed = record["policies"]["maze6-td3-sarl"]["seeds"]["0"]
    assert (
        seed["sidecar"]["inputs"]["representation"]["sha256"] == record["representation"]["sha256"]
    )
    assert len(seed["evals"]) == seed["sidecar"]["progress"]["eval_lines"] >= 1
    # each code record once, by digest; a chain names it
    digest = record["representation"]["sidecar"]["code"]["digest"]
    assert store.code({"digest": digest})["sources_sha256"].startswith("sha256:")


@SLOW_RUN
def test_the_report_and_figures_render_again_from_the_records_alone(recorded, tmp_path):
    root, scale, report, _ = recorded
    copy = tmp_path / "clone" / "RESULTS.md"  # as a fresh clone holds it: report and records
    shutil.copytree(report.parent, copy.parent)
    notes = {p.name: json.loads(p.read_text()) for p in (copy.parent / "figures").glob("*.json")}
    assert set(notes) == {"curves-maze6.json"}
    for png in (copy.parent / "figures").glob("*.png"):
        png.unlink()  # redrawn from the records
    result = invoke("--scale", str(scale), "--report-only", "--report", str(copy))
    assert result.exit_code == 0, result.output
    assert copy.read_text() == report.read_text()
    again = json.loads((copy.parent / "figures" / "curves-maze6.json").read_text())
    assert again["data_sha256"] == notes["curves-maze6.json"]["data_sha256"]
    assert set(again["records"]) == {"maze6-sarl-s0", "maze6-mdp-h-s0"}
    text = report.read_text()
    assert "**Status: finished.** All 4 chains of the scale are recorded." in text
    assert "from the records in `records/tiny`" in text and "byte for byte" in text
    assert "![curves maze6](figures/curves-maze6.png)" in text


@SLOW_RUN
def test_a_recorded_chain_never_runs_again_and_another_request_makes_it_stale(recorded, tmp_path):
    root, scale, report, _ = recorded
    clone = tmp_path / "clone"
    shutil.copytree(report.parent, clone)
    args = ["--scale", str(scale), "--work", str(tmp_path / "new-work")]
    result = invoke(*args, "--report", str(clone / "RESULTS.md"), "--device", "cpu")
    assert result.exit_code == 0, result.output
    assert "4 of 4 chains are recorded; 0 to run" in result.output
    assert not (tmp_path / "new-work" / "runs").exists()  # nothing ran on the new machine
    longer = tmp_path / "tiny.toml"
    longer.write_text(TINY_SCALE.replace("policy_steps = 100", "policy_steps = 200"))
    run = Experiment(load_scale(str(longer)), tmp_path / "w", tmp_path / "f")
    chains = build_chains(run, build_tasks(run, Execution()))
    store = RecordStore(clone / "records" / "tiny")
    states = {c.name: recorded_state(store, run, c) for c in chains}
    # the policies' request changed; the references train no policy at this scale
    assert states == {"maze6-sarl-s0": "stale", "maze6-mdp-h-s0": "stale",
                      "maze6-oracle-s0": "done", "maze6-random-s0": "done"}  # fmt: skip


@SLOW_RUN
def test_report_only_refuses_to_thin_a_report_and_force_replaces_it(recorded, tmp_path):
    _, scale, report, _ = recorded
    clone = tmp_path / "clone"
    shutil.copytree(report.parent, clone)
    (clone / "records" / "tiny" / "chains" / "maze6-sarl-s0.json.gz").unlink()
    before = (clone / "RESULTS.md").read_text()
    args = ["--scale", str(scale), "--report-only", "--report", str(clone / "RESULTS.md")]
    refused = invoke(*args)
    assert refused.exit_code != 0
    (line,) = refused.output.strip().splitlines()
    assert "reads 4 finished chains, the records 3: missing maze6-sarl-s0; --force" in line
    assert (clone / "RESULTS.md").read_text() == before
    forced = invoke(*args, "--force")
    assert forced.exit_code == 0, forced.output
    assert (
        "3 of 4 chains are recorded; waiting for `maze6-sarl-s0`"
        in (clone / "RESULTS.md").read_text()
    )


def test_a_report_from_before_records_is_replaced_only_with_force(tmp_path):
    scale = tmp_path / "tiny.toml"
    scale.write_text(TINY_SCALE)
    old = tmp_path / "RESULTS.md"
    old.write_text("# Reproduction results: `--scale tiny`\n\nWritten from a work folder.\n")
    result = invoke("--scale", str(scale), "--report-only", "--report", str(old))
    assert result.exit_code != 0 and "was not rendered from records" in result.output
    assert old.read_text().endswith("Written from a work folder.\n")


def test_a_budget_starts_no_chain_whose_estimate_does_not_fit(tmp_path):
    """With 5.2 minutes, 5 of them kept back for the records, no tiny chain fits: none starts
    and the report says what it waits for."""
    scale = tmp_path / "tiny.toml"
    scale.write_text(TINY_SCALE)
    args = ["--scale", str(scale), "--work", str(tmp_path / "w"), "--budget", "5.2"]
    result = invoke(*args, "--device", "cpu")
    assert result.exit_code == 0, result.output
    assert re.search(r"not started: maze6-sarl-s0, estimated [\d.]+ min, collect maze6 needs "
                     r"[\d.]+ min, more than a whole job of 0.2 min, and cannot resume",
                     result.output)  # fmt: skip
    assert "0 chains ran and were recorded; 4 left for a later job" in result.output
    assert not (tmp_path / "w" / "runs").exists()
    assert "0 of 4 chains are recorded" in (tmp_path / "w" / "RESULTS.md").read_text()


def test_a_chain_record_is_the_same_bytes_for_the_same_record():
    record = {"chain": "a", "values": [1.5, None, "x"]}
    assert gzip_json(record) == gzip_json(json.loads(json.dumps(record)))
    assert json.loads(gzip.decompress(gzip_json(record))) == record


def recorded_chain(tmp_path, scale: str, name: str):
    """A copy of a committed scale's records, one chain of the scale's, and its record."""
    records = tmp_path / "records"
    shutil.copytree(ROOT / "examples" / "records" / scale, records)
    store = RecordStore(records)
    run = Experiment(load_scale(scale), tmp_path / "w", tmp_path / "f")
    chain = next(c for c in build_chains(run, build_tasks(run, Execution())) if c.name == name)
    return store, run, chain, store.read(name)


def state_after(store, run, chain, record, edit) -> str:
    """The chain's state once its record's request is edited in place by ``edit``."""
    changed = json.loads(json.dumps(record))
    edit(changed["request"])
    store.chain_path(chain.name).write_bytes(gzip_json(changed))
    return recorded_state(store, run, chain)


def test_a_setting_added_since_a_chain_was_recorded_leaves_it_done_at_its_former_value(tmp_path):
    """A record from before a setting existed (here ``min_rel_delta``, and the plan's and the
    SB3 algorithms' settings on learners, which never read them) is done while the setting
    keeps its former value; one naming a setting that no longer exists is stale."""
    store, run, chain, record = recorded_chain(tmp_path, "smoke", "maze6-mdp-h-s0")
    assert recorded_state(store, run, chain) == "done"

    def older(request):
        del request["representation"]["min_rel_delta"]
        for policy in request["policies"].values():
            for name in (*settings_owned_by("plan:"), *settings_owned_by("sb3:NAME:")):
                policy["config"].pop(name, None)

    def retired(request):
        next(iter(request["policies"].values()))["config"]["a_retired_setting"] = 1

    assert state_after(store, run, chain, record, older) == "done"
    assert state_after(store, run, chain, record, retired) == "stale"


def test_a_plan_recorded_before_plan_untried_counts_as_model_and_is_stale(tmp_path):
    """``plan_untried`` came with the default ``excluded``; a plan recorded before it valued
    untried pairs by T̄ and R̄ (``model``), so its chain is stale, and a learner's is not."""
    store, run, chain, record = recorded_chain(tmp_path, "smoke", "maze6-sarl-s0")
    assert recorded_state(store, run, chain) == "done"
    plans = [n for n, p in record["request"]["policies"].items() if p["algo"] == "plan"]
    assert plans

    def before_plan_untried(request):
        for policy in request["policies"].values():
            policy["config"].pop("plan_untried", None)

    def learners_before_it(request):
        for policy in request["policies"].values():
            if policy["algo"] != "plan":
                policy["config"].pop("plan_untried", None)

    assert state_after(store, run, chain, record, before_plan_untried) == "stale"
    assert state_after(store, run, chain, record, learners_before_it) == "done"


@pytest.mark.parametrize("scale", scale_names())
def test_every_committed_report_renders_again_from_its_records_or_says_it_cannot(scale, tmp_path):
    """A committed report rendered from records is what its records render now: edited by
    hand, or a record changed without its report, and this fails. A report without records
    says so in its first lines."""
    path = ROOT / committed_report(scale)
    if not path.exists():
        pytest.skip(f"no committed report of --scale {scale}")
    text = path.read_text()
    if RECORDED_LINE.search(text) is None:
        assert SNAPSHOT in "\n".join(text.splitlines()[:4])
        return
    copy = tmp_path / path.name  # the report, its records and figures, as in examples/
    shutil.copy(path, copy)
    shutil.copytree(path.parent / "records" / scale, tmp_path / "records" / scale)
    figures = f"figures-{scale}"
    if (path.parent / figures).exists():  # an unfinished scale may have drawn none yet
        shutil.copytree(path.parent / figures, tmp_path / figures)
    args = ["--scale", scale, "--report-only", "--report", str(copy)]
    result = invoke(*args)
    assert result.exit_code == 0, result.output
    assert copy.read_text() == text, (
        f"{path.name} is not what its records render: run `sarl reproduce --scale {scale} "
        f"--report-only --report {committed_report(scale)}`"
    )
    assert "drew " not in result.output  # each committed figure draws its records' data
    for png in (path.parent / figures).glob("*.png"):
        assert (tmp_path / figures / png.name).read_bytes() == png.read_bytes(), png.name


@pytest.mark.parametrize("scale", scale_names())
def test_a_cost_measured_from_records_is_what_the_committed_records_sum_to(scale):
    """A scale whose cost (its ``--help`` line) says it was measured from its records quotes
    the CPU and wall hours its committed records add up to, so a chain recorded since cannot
    leave the figure stale."""
    from sarl_cli.experiments.cost import cost_of

    cost = load_scale(scale).cost
    if "measured from its records" not in cost:
        pytest.skip(f"--scale {scale}'s cost is not quoted from its records")
    store = RecordStore(ROOT / "examples" / "records" / scale)
    summed = cost_of(command for record in store.chains() for command in record["commands"])
    cpu_hours, wall_hours = sum(summed.cpu_s.values()) / 3600, sum(summed.wall_s.values()) / 3600
    assert re.match(rf"{cpu_hours:.1f} CPU hours", cost), (cost, summed.describe())
    fits = re.search(r"\(fits (\d+\.\d)\)", cost)
    assert fits is None or fits[1] == f"{summed.cpu_s['fit-repr'] / 3600:.1f}", cost
    quoted_wall = re.search(r"(\d+\.\d) h of wall time|(\d+) minutes of wall time", cost)
    assert quoted_wall is not None, cost
    wall = float(quoted_wall[1]) if quoted_wall[1] else float(quoted_wall[2]) / 60
    assert abs(wall - wall_hours) <= 0.05 + (0 if quoted_wall[1] else 5 / 60), (cost, wall_hours)


def test_the_records_page_recomputes_a_committed_reports_interval():
    """The records page's plain-Python example prints a row of the committed decisive report
    (one whose interval is not all zeros, so another generator would print other bounds)."""
    import subprocess
    import sys

    page = (ROOT / "docs" / "reference" / "records.md").read_text()
    (code,) = re.findall(r"```python\n(.*?)```", page, re.S)
    printed = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
    report = (ROOT / "examples" / "RESULTS-decisive.md").read_text()
    assert f"| maze14-dqn-random (calibration) | 10 | {printed} |" in report


@SLOW_RUN
def test_a_recorded_like_chain_on_this_cpu_replaces_the_model(recorded):
    """Estimates come from what like tasks cost when recorded on this CPU, else the model."""
    from sarl_cli.experiments.cost import this_cpu
    from sarl_cli.experiments.estimates import cpu_history, estimate, modelled_seconds

    root, scale, report, _ = recorded
    run = Experiment(load_scale(str(scale)), root / "work", root / "f")
    chains = {c.name: c for c in build_chains(run, build_tasks(run, Execution()))}
    records = list(RecordStore(report.parent / "records" / "tiny").chains())
    history = cpu_history(run, list(chains.values()), records, this_cpu())
    (fit,) = [c for c in records[-1]["commands"] if c["command"].split()[1] == "fit-repr"]
    chain = chains[records[-1]["chain"]]
    assert history.seconds[("fit-repr", chain.env, chain.method)] == fit["wall_s"]
    assert estimate(run, chain, list(chain.tasks), history).basis == "recorded"
    elsewhere = cpu_history(run, list(chains.values()), records, "another CPU")
    modelled = estimate(run, chain, list(chain.tasks), elsewhere)
    assert modelled.basis == "model"
    assert modelled.minutes * 60 == pytest.approx(
        sum(modelled_seconds(run, task) for task in chain.tasks)
    )


def test_chains_that_name_none_of_the_scale_and_a_bad_budget_are_one_line(tmp_path):
    scale = tmp_path / "tiny.toml"
    scale.write_text(TINY_SCALE)
    args = ["--scale", str(scale), "--work", str(tmp_path / "w")]
    none = invoke(*args, "--chains", "maze14-*")
    assert none.exit_code != 0
    assert none.output.strip() == "error: --chains 'maze14-*' names none of the scale's chains"
    bad = invoke(*args, "--budget", "0")
    assert bad.exit_code != 0 and "--budget must be positive" in bad.output
    assert not (tmp_path / "w" / "records").exists()


def test_commit_chain_commits_the_records_alone_when_the_report_does_not_render(tmp_path):
    """``examples/commit_chain.sh``, a job's hook, must not commit under "rendered again" when
    the render failed (its first command failing inside an ``if`` once passed unnoticed): the
    records land alone, with a message that says so, and nothing else is committed."""
    import os
    import subprocess
    import sys

    repo = tmp_path / "repo"
    (repo / "examples").mkdir(parents=True)
    shutil.copy(ROOT / "examples" / "commit_chain.sh", repo / "examples" / "commit_chain.sh")
    # The render's last step succeeds here, so only the report's own failure can stop it.
    (repo / "examples" / "sync_readme.py").write_text("")
    env = {
        **os.environ,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
        "GIT_AUTHOR_NAME": "t",
        "GIT_AUTHOR_EMAIL": "t@example.org",
        "GIT_COMMITTER_NAME": "t",
        "GIT_COMMITTER_EMAIL": "t@example.org",
        "SARL_CHAIN": "no-such-chain",
    }

    def git(*args):
        return subprocess.run(
            ["git", *args], cwd=repo, env=env, capture_output=True, text=True, check=True
        ).stdout

    git("init", "-q")
    git("add", "-A")
    git("commit", "-q", "-m", "start")
    record = repo / "examples" / "records" / "no-such-scale" / "chains" / "x.json.gz"
    record.parent.mkdir(parents=True)
    record.write_bytes(gzip.compress(b"{}"))
    (repo / "examples" / "unrelated.txt").write_text("not a record")

    done = subprocess.run(
        ["bash", "examples/commit_chain.sh", "no-such-scale"],
        cwd=repo,
        env=env,
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    assert "did not render" in done.stderr
    assert git("log", "-1", "--format=%s").strip().endswith("(its report not rendered again)")
    assert git("show", "--name-only", "--format=", "HEAD").split() == [
        "examples/records/no-such-scale/chains/x.json.gz"
    ]
