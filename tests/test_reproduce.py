"""sarl reproduce: scales, groups and commands; what a rerun skips, resumes or redoes; the report
from fabricated runs; and the whole pipeline (slow)."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from policy_checkpoints import write_policy_checkpoint
from typer.testing import CliRunner

from sarl_cli.checkpoint import CheckpointError
from sarl_cli.cli import app
from sarl_cli.data import load_dataset
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.data.status import dataset_up_to_date
from sarl_cli.envs import resolve_env
from sarl_cli.experiments import census, comparisons, groups
from sarl_cli.experiments.chains import build_chains
from sarl_cli.experiments.claims import CLAIMS
from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.report import Invocation, render_report
from sarl_cli.experiments.report_tables import policy_rows, run_folder_rows
from sarl_cli.experiments.report_text import CONTROLS_SECTION, section
from sarl_cli.experiments.scale import load_scale, scale_names
from sarl_cli.experiments.tasks import Commands, Execution, build_tasks
from sarl_cli.methods import ReprConfig
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.seed_status import group_status as policy_state
from sarl_cli.repr.status import representation_up_to_date


def test_a_dataset_is_reused_only_when_its_recipe_matches(maze6_store, tmp_path):
    path, attrs = maze6_store
    assert dataset_up_to_date(path, "sarl/Maze6-v0", 600)
    assert not dataset_up_to_date(path, "sarl/Maze6-v0", 700)
    assert not dataset_up_to_date(path, "sarl/Maze14-v0", 600)
    assert not dataset_up_to_date(tmp_path / "missing.zarr", "sarl/Maze6-v0", 600)


def _sidecar(path: Path, meta: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"weights")
    path.with_name(path.name + ".json").write_text(json.dumps(meta))


def test_a_representation_is_refit_when_its_config_or_dataset_changes(
    tiny_maze_store, maze6_store, tmp_path
):
    config = ReprConfig(method="sarl", epochs=3)
    fingerprint = load_dataset(tiny_maze_store).meta["fingerprint"]
    ckpt = tmp_path / "r.pt"
    assert not representation_up_to_date(ckpt, config, tiny_maze_store)
    _sidecar(
        ckpt, {"config": config.to_dict(), "inputs": {"dataset": {"fingerprint": fingerprint}}}
    )
    assert representation_up_to_date(ckpt, config, tiny_maze_store)
    assert not representation_up_to_date(ckpt, config, maze6_store[0])  # another dataset
    assert not representation_up_to_date(ckpt, config.replace(epochs=4), tiny_maze_store)


def test_a_reference_checkpoint_is_reused(tiny_maze_store, tmp_path):
    """A reference's checkpoint records the config its data fixed (the oracle's latent size,
    no epochs): that is the config a rerun must compare with, or it refits every time."""
    fit = CliRunner().invoke(
        app,
        [
            "fit-repr",
            "--method",
            "oracle",
            "--data",
            str(tiny_maze_store),
            "--out",
            str(tmp_path / "o.pt"),
        ],
    )
    assert fit.exit_code == 0, fit.output
    recorded = json.loads((tmp_path / "o.pt.json").read_text())["config"]
    assert recorded != ReprConfig(method="oracle").to_dict()  # the data fixed some sizes
    config = ReprConfig(method="oracle")  # the CLI's defaults, the method's own patience
    assert representation_up_to_date(tmp_path / "o.pt", config, tiny_maze_store)
    assert not representation_up_to_date(tmp_path / "o.pt", config.replace(seed=1), tiny_maze_store)


def test_a_checkpoint_from_before_a_setting_existed_counts_at_its_default(
    tiny_maze_store, tmp_path
):
    """Adding a setting must not make every finished representation stale; a sidecar that
    names a setting that no longer exists is stale."""
    path = tmp_path / "o.pt"
    args = ["fit-repr", "--method", "oracle", "--data", str(tiny_maze_store), "--out", str(path)]
    assert CliRunner().invoke(app, args).exit_code == 0
    sidecar = tmp_path / "o.pt.json"
    meta = json.loads(sidecar.read_text())
    config = ReprConfig(method="oracle", min_delta=0.0, min_rel_delta=0.0)  # as reproduce pins
    del meta["config"]["min_delta"]  # as written before they existed: any decrease counted
    del meta["config"]["min_rel_delta"]
    sidecar.write_text(json.dumps(meta))
    assert representation_up_to_date(path, config, tiny_maze_store)
    meta["config"]["retired_setting"] = 1
    sidecar.write_text(json.dumps(meta))
    assert not representation_up_to_date(path, config, tiny_maze_store)


def test_policy_groups_are_skipped_resumed_or_restarted(tmp_path):
    config = PolicyConfig(algo="dqn", steps=100)

    def write(seed: int, complete: bool, sha: str = "r1", steps: int = 100, batched=True):
        meta = {
            "config": config.replace(seed=seed, steps=steps).to_dict(),
            "inputs": {"representation": {"sha256": sha}},
            "progress": {"complete": complete},
        }
        if batched:  # the batched engine records the open episode a resume replays
            meta["open_episode"] = {"started": {"seed": seed}, "actions": [], "return": 0.0}
        write_policy_checkpoint(tmp_path / f"seed-{seed}" / "checkpoint.pt", meta)

    assert policy_state(tmp_path, 2, config, "r1") == "resume"  # nothing yet
    write(0, True)
    write(1, False)
    assert policy_state(tmp_path, 2, config, "r1") == "resume"
    write(1, True)
    assert policy_state(tmp_path, 2, config, "r1") == "done"
    assert policy_state(tmp_path, 2, config, "r2") == "restart"  # another representation
    write(1, True, steps=50)
    assert policy_state(tmp_path, 2, config, "r1") == "resume"  # fewer steps: it trains on
    write(1, True, steps=200)
    assert policy_state(tmp_path, 2, config, "r1") == "restart"  # more steps than asked
    write(1, False, batched=False)
    assert policy_state(tmp_path, 2, config, "r1") == "restart"  # the per-seed loop's partial
    write(1, True, batched=False)
    assert policy_state(tmp_path, 2, config, "r1") == "done"  # a finished one is still reused


def test_sarl_and_the_reproduction_judge_a_seed_by_one_rule(tiny_policy_setup, tmp_path):
    """A half-finished seed with another encoder precision cannot resume (its replayed frame
    would encode to other bits): fit-policy refuses it and the reproduction restarts it. A
    finished one is kept by both: the precision says how it computed, not what."""
    from sarl_cli.checkpoint import file_sha256
    from sarl_cli.policy.stage import fit_policies, plan_jobs

    repr_path = tiny_policy_setup["mdp-h"]
    config = PolicyConfig(algo="dqn", steps=200, start_steps=50, eval_every=100)
    bf16 = config.replace(encoder_precision="bf16")
    sha = file_sha256(repr_path)

    def fit_policy(cfg, resume=False):
        return plan_jobs(
            cfg, [0], "sarl/Maze-v0", {"size": 3}, repr_path, out, resume, False, "cpu"
        )

    out = tmp_path / "run"
    fit_policies(config, [0], repr_path, out=out)
    assert policy_state(out, 1, bf16, sha) == "done"
    jobs, done, _ = fit_policy(bf16, resume=True)
    assert (jobs, done) == ([], [0])
    meta = json.loads((out / "seed-0" / "checkpoint.pt.json").read_text())
    meta["progress"]["complete"] = False  # as if killed after its first checkpoint
    write_policy_checkpoint(out / "seed-0" / "checkpoint.pt", meta)
    assert policy_state(out, 1, config, sha) == "resume"
    assert fit_policy(config, resume=True)[0][0].resume
    assert policy_state(out, 1, bf16, sha) == "restart"
    with pytest.raises(CheckpointError, match=r"other settings \(encoder_precision\)"):
        fit_policy(bf16, resume=True)


@pytest.mark.slow
@pytest.mark.parametrize("jobs", [1, 2])
def test_smoke_reproduction_runs_end_to_end_and_renders_again_from_its_records(tmp_path, jobs):
    """About 10 minutes on 2 cores: every stage, figure and the report at the smoke scale, as
    `sarl reproduce --budget` runs it from any folder; a rerun runs no chain and keeps the
    report; with the work folder deleted, `--report-only` renders the same report from the
    records, byte for byte, and draws each figure from the same data."""
    command = [sys.executable, "-m", "sarl_cli", "reproduce", "--scale", "smoke", "--budget", "120"]
    command += ["--work", "work", "--report", "RESULTS.md", "--jobs", str(jobs), "--device", "cpu"]
    subprocess.run(command, check=True, capture_output=True, cwd=tmp_path)
    text = (tmp_path / "RESULTS.md").read_text()
    assert text.count("**") >= 10 and "robust to unseen distractors" in text
    assert "**Status: finished.** All 34 chains of the scale are recorded." in text
    notes = {}
    for name in ("pca-maze14", "pca-robot8", "curves-maze5-distractors", "curves-robot8"):
        assert (tmp_path / "figures" / f"{name}.png").exists()
        notes[name] = json.loads((tmp_path / "figures" / f"{name}.json").read_text())
    again = subprocess.run(command, check=True, capture_output=True, text=True, cwd=tmp_path)
    # 34 chains: 5 datasets, 34 representations and 39 policy tasks, all recorded
    assert "34 of 34 chains are recorded; 0 to run" in again.stdout
    assert "RESULTS.md stands as rendered" in again.stdout
    assert (tmp_path / "RESULTS.md").read_text() == text
    assert "robot3-dqn-oracle-400steps (calibration, beyond the budget)" in text
    assert "not decided at this scale" in text and "## Planning (beyond the paper)" in text
    shutil.rmtree(tmp_path / "work")
    shutil.rmtree(tmp_path / "figures")
    only = [sys.executable, "-m", "sarl_cli", "reproduce", "--scale", "smoke", "--report-only"]
    subprocess.run([*only, "--report", "RESULTS.md"], check=True, capture_output=True, cwd=tmp_path)
    assert (tmp_path / "RESULTS.md").read_text() == text
    for name, note in notes.items():
        redrawn = json.loads((tmp_path / "figures" / f"{name}.json").read_text())
        assert redrawn["data_sha256"] == note["data_sha256"], name


def _scale_run(scale: str, work: Path) -> Experiment:
    return Experiment(load_scale(scale), work, work / "figures")


def _report(run: Experiment) -> str:
    made_by = f"sarl reproduce --scale {run.scale.name}"
    return render_report(run, Invocation(f"{made_by} --report-only", made_by))


def _policy_tasks(run: Experiment, monkeypatch) -> list[tuple]:
    """(group, representation seed, `sarl fit-policy` arguments) of every policy task, as if
    none had run."""
    monkeypatch.setattr(Experiment, "part_state", lambda self, group, seed: "restart")
    decide = Commands(run, Execution())
    tasks = [t for t in build_tasks(run, Execution()) if t.kind == "fit-policy"]
    return [(*task.target, decide(task)[0][1:]) for task in tasks]


def _policy_commands(run: Experiment, monkeypatch) -> list[list[str]]:
    return [command for _, _, command in _policy_tasks(run, monkeypatch)]


@pytest.mark.parametrize(
    "scale", ["smoke", "decisive", "robot", "sensitivity", "continuous", "dmc"]
)
def test_a_report_before_any_run_names_what_is_missing(scale, tmp_path):
    """Every scale's report can be written before anything has run (so it can be committed
    while a scale runs): each policy group reads as unfinished, each claim waits."""
    run = _scale_run(scale, tmp_path)
    text = _report(run)
    for group in run.policy_groups():
        assert f"| {run.policy_folder(group).name}" in text
        assert f"0 of {run.scale.policy_seeds} finished" in text


def test_every_shipped_scale_loads_and_names_only_envs_it_sizes():
    paper_envs = ("maze6", "maze14", "maze5-distractors", "robot3", "robot8")
    assert scale_names() == [
        "smoke", "quick", "decisive", "robot", "sensitivity", "continuous", "dmc", "paper"
    ]  # fmt: skip
    for name in scale_names():
        scale = load_scale(name)
        assert set(scale.repr_envs) <= set(scale.envs) and scale.cost
    for name in ("smoke", "quick", "paper"):
        assert load_scale(name).envs == paper_envs
    # each claim's envs run at the scale that decides it, and at no other shipped scale that
    # decides claims (two deciding scales never size one env differently)
    for claim in CLAIMS:
        deciding = Experiment(load_scale(claim.decided_by), Path("w"), Path("f"))
        assert claim.runs_at(deciding)
    assert not set(load_scale("decisive").envs) & set(load_scale("robot").envs)
    paper = load_scale("paper")
    assert paper.policy_seeds == 10 and {paper.plan(e).repr_seeds for e in paper.envs} == {3}


def test_a_scale_file_of_a_users_own_runs_and_a_wrong_one_is_one_line(tmp_path):
    own = tmp_path / "mine.toml"
    text = load_scale("sensitivity").source.read_text()
    own.write_text(text.replace("policy_steps = 6000", "policy_steps = 600"))
    scale = load_scale(own)
    assert scale.name == "mine" and scale.plan("maze14").policy_steps == 600
    for bad, message in (
        (text.replace('"sensitivity"', '"sensitivty"'), "unknown groups ['sensitivty']"),
        (text.replace("policy_seeds = 10", "policy_seeds = 0"), "policy_seeds must be"),
        (text.replace("samples = 8000", "sample = 8000"), "unknown keys ['sample']"),
        ("cost = ", "not TOML"),
    ):
        own.write_text(bad)
        args = ["reproduce", "--scale", str(own), "--report-only", "--work", str(tmp_path / "w")]
        result = CliRunner().invoke(app, args)
        assert result.exit_code != 0 and message in result.output, result.output
        assert "Traceback" not in result.output and len(result.output.strip().splitlines()) <= 3
    result = CliRunner().invoke(app, ["reproduce", "--scale", "huge", "--work", str(tmp_path)])
    assert result.exit_code != 0 and "neither a scale of sarl's" in result.output


def test_the_robot_scale_runs_the_robot_alone(tmp_path):
    from sarl_cli.repr_config import LEARNED_METHODS, REFERENCE_METHODS

    run = _scale_run("robot", tmp_path)
    assert {g.env for g in run.policy_groups()} == {"robot3", "robot8"}
    assert {p.name for p in run.artifacts() if p.suffix == ".zarr"} == {
        "robot3.zarr",
        "robot8.zarr",
    }
    fitted = {(env, method) for env, method, _ in run.repr_jobs()}
    assert {m for e, m in fitted if e == "robot8"} == {*LEARNED_METHODS, *REFERENCE_METHODS}
    assert {m for e, m in fitted if e == "robot3"} == {"sarl", "mdp-h", *REFERENCE_METHODS}
    assert not [g for g in run.policy_groups() if g.role == "sensitivity"]
    # the paper's pairings and the plan; no algorithm for box actions on a discrete env
    assert {g.algo for g in run.policy_groups("robot3") if g.role == "paper"} == {
        "td3",
        "dqn",
        "plan",
    }


def test_each_calibration_variant_is_the_oracle_calibration_with_its_settings_changed(tmp_path):
    CALIBRATION_VARIANTS = groups.CALIBRATION_VARIANTS

    run = _scale_run("robot", tmp_path)
    (paper,) = [
        g
        for g in run.policy_groups("robot8")
        if g.role == "reference" and g.method == "oracle" and not g.remedy
    ]
    variants = [g for g in run.policy_groups("robot8") if g.remedy in CALIBRATION_VARIANTS]
    assert [g.remedy for g in variants] == list(CALIBRATION_VARIANTS)
    folders = {run.policy_folder(g) for g in [paper, *variants]}
    assert len(folders) == 1 + len(variants)
    for group in variants:
        changes = dict(CALIBRATION_VARIANTS[group.remedy][1])
        assert run.policy_config(group) == run.policy_config(paper).replace(**changes)
        assert run.policy_config(group) != run.policy_config(paper)  # each variant is a change
    assert not [g for g in run.policy_groups("robot3") if g.remedy in CALIBRATION_VARIANTS]


def test_a_scales_dqn_deviation_reaches_every_dqn_group_of_its_env_and_its_command(
    tmp_path, monkeypatch
):
    """robot8's DQN learning rate at the robot scale (a stated deviation from Table 2) is in
    the config and the `sarl fit-policy` command of every robot8 DQN group, the references'
    too; TD3 on robot8 and DQN on robot3 keep Table 2's; a group's own change wins: the
    calibration variants' and the symmetric pairings' (DQN at Table 2's, TD3 at the tuned)."""
    run = _scale_run("robot", tmp_path)
    lr = {(g.env, g.name): run.policy_config(g).lr for g in run.policy_groups()}
    for group in run.policy_groups():
        expected = 1e-4 if (group.env, group.algo) == ("robot8", "dqn") else 5e-4
        if group.remedy in ("table2-lr", "double-q", "table2"):
            expected = 5e-4
        if group.remedy == "tuned":
            expected = 1e-4
        assert lr[(group.env, group.name)] == expected, group.name
    tuning = {g.name for g in run.policy_groups("robot8") if g.role == "tuning"}
    assert tuning == {"robot8-dqn-mdp-h-table2", "robot8-td3-sarl-tuned"}
    assert any(g.method == "random" and g.env == "robot8" for g in run.policy_groups())
    # its evaluation protocol reaches every algorithm on robot8, the variants too but the one
    # that checks the verdict under greedy evaluations; not robot3
    epsilon = {g.name: run.policy_config(g).eval_epsilon for g in run.policy_groups()}
    greedy = run.calibration_variant("robot8", None, "greedy").name
    assert {epsilon[g.name] for g in run.policy_groups("robot8")} == {0.05, 0.0}
    assert [name for name in epsilon if epsilon[name] == 0.0 and "robot8" in name] == [greedy]
    assert {g.algo for g in run.policy_groups("robot8")} == {"td3", "dqn", "plan"}
    assert {epsilon[g.name] for g in run.policy_groups("robot3")} == {0.0}

    commands = _policy_commands(run, monkeypatch)
    dqn = [c for c in commands if "dqn" in c and any("Robot8" in a or a == "robot8" for a in c)]
    assert dqn and all("--set=lr=0.0001" in c or "--set=lr=0.0005" in c for c in dqn)
    td3 = [c for c in commands if c[c.index("--algo") + 1] == "td3" and "tuned" not in c[-2]]
    assert td3 and not any(a.startswith("--set=lr") for c in td3 for a in c)


def test_every_groups_command_sets_what_its_config_says(tmp_path, monkeypatch):
    """`sarl fit-policy` reads each group's `--set` flags back to the config the reproduction
    checks finished runs against (a bool written as Python's `True` was refused), on every
    scale."""
    from sarl_cli.commands.common import parse_key_values

    for scale in scale_names():
        run = _scale_run(scale, tmp_path / scale)
        tasks = _policy_tasks(run, monkeypatch)
        assert [g for g, *_ in tasks] == [
            g for g in run.policy_groups() for _ in run.seed_parts(g)
        ]  # fmt: skip
        for group, repr_seed, command in tasks:
            assert f"-s{repr_seed}.pt" in command[command.index("--repr") + 1]
            sets = [a.removeprefix("--set=") for a in command if a.startswith("--set=")]
            expected = run.policy_config(group)
            base = PolicyConfig(
                algo=group.algo,
                steps=expected.steps,
                eval_every=expected.eval_every,
                eval_episodes=expected.eval_episodes,
            )
            assert base.replace(**parse_key_values(sets, "--set")) == expected, group.name


@pytest.mark.usefixtures("fabricated_representations")
def test_a_fallen_calibration_reads_what_each_calibration_variant_says(tmp_path):
    """robot8's failed oracle calibration names its fall, then what each finished variant
    reached on the same budget, with the mean Q of each against the robot's bound."""
    oracle_calibration = comparisons.oracle_calibration
    run = _scale_run("robot", tmp_path)
    double = run.calibration_variant("robot8", None, "double-q")
    paper = run.group("robot8", "dqn", method="oracle", role="reference")

    def evals(rates, q):
        def per_seed(seed):
            return [
                {"env_step": 3000 * (k + 1), "success_rate": rate, "mean_return": 0.0}
                | {"mean_length": 50.0, "q_mean": q}
                for k, rate in enumerate(rates)
            ]

        return per_seed

    def episodes(seed):
        return [{"episode": 0, "env_step": 30_000, "length": 200, "return": 0.0, "success": 0}]

    def fake(group, rates, q):
        _fake_group(run, group, "sarl/Robot8-v0", episodes, evals(rates, q))

    fake(paper, [0.7, 0.2], 1.3)
    (problem,) = oracle_calibration(run, "robot8")
    assert "peaked at 0.70 at step 3000 and fell" in problem and "beyond the paper" not in problem
    fake(double, [0.6, 0.9], 0.6)
    (problem,) = oracle_calibration(run, "robot8")
    assert "and fell" in problem
    assert (
        "at this scale's settings oracle DQN's final success is 0.20 (fails) and its mean Q at "
        "the last evaluation 1.30 (largest seed 1.30), where no value on robot8 can exceed 1"
    ) in problem
    assert problem.endswith(
        "with the Double DQN target (beyond the paper) at Table 2's learning rate oracle DQN's "
        "final success is 0.90 (passes) and its mean Q at the last evaluation 0.60 (largest "
        "seed 0.60)"
    )
    assert "Table 2's learning rate of 5e-4" not in problem  # that variant has not run


def test_each_sensitivity_group_changes_one_setting_of_the_paper_group(tmp_path):
    run = _scale_run("decisive", tmp_path)
    sensitivity = [g for g in run.policy_groups("maze14") if g.role == "sensitivity"]
    assert len(sensitivity) == len(groups.SENSITIVITY)
    folders = {run.policy_folder(g) for g in run.policy_groups("maze14")}
    assert len(folders) == len(run.policy_groups("maze14"))  # every group its own folder
    for group in sensitivity:
        config = run.policy_config(group).to_dict()
        paper = run.policy_config(run.group("maze14", group.algo)).to_dict()
        changed = {key for key in config if config[key] != paper[key]}
        assert changed == {key for key, _ in group.settings}
    assert not [g for g in run.policy_groups("maze6") if g.role == "sensitivity"]
    # the sensitivity scale's maze14 runs are the decisive scale's, so either can reuse them
    alone = _scale_run("sensitivity", tmp_path / "alone")
    for group in alone.policy_groups("maze14"):
        assert alone.policy_config(group) == run.policy_config(group)
    assert set(alone.repr_jobs()) <= set(run.repr_jobs())
    for size in ("samples", "epochs", "policy_steps"):
        assert getattr(alone.scale.plan("maze14"), size) == getattr(run.scale.plan("maze14"), size)


def test_the_continuous_scale_runs_latent_td3_against_td3_on_raw_actions_and_sac(tmp_path):
    run = _scale_run("continuous", tmp_path)
    groups = [(g.algo, g.method) for g in run.policy_groups()]
    assert groups == [("td3", "sarl"), ("td3-raw", "mdp-h"), ("td3", "oracle"), ("sac", "sarl")]
    assert {m for _, m, _ in run.repr_jobs()} == {"sarl", "mdp-h", "oracle", "random"}
    assert len({run.policy_folder(g) for g in run.policy_groups()}) == 4


@pytest.mark.usefixtures("fabricated_representations")
def test_the_header_names_a_scales_dqn_deviation_and_what_its_calibration_variants_measured(
    tmp_path,
):
    """The robot scale's DQN learning rate on robot8 is named in the report's header with its
    reason, and once the oracle at the scale's settings and at Table 2's have run, with what
    each reached and its mean Q against the robot's bound."""
    run = _scale_run("robot", tmp_path)
    text = _report(run)
    # the groups whose own settings override a deviation are named, as they run
    assert (
        "except every DQN group on robot8 but `robot8-dqn-oracle-table2-lr`, "
        "`robot8-dqn-oracle-double-q` and `robot8-dqn-mdp-h-table2`: a learning rate of 1e-4"
    ) in text
    assert "measured:" not in text  # nothing has run
    assert (
        "except every group on robot8 but `robot8-dqn-oracle-greedy`: ε-greedy "
        "evaluations at ε = 0.05"
    ) in text

    def logs(rate, q):
        def episodes(seed):
            return [{"episode": 0, "env_step": 40_000, "length": 90, "return": 0.0, "success": 1}]

        def evals(seed):
            return [
                {"env_step": 40_000, "success_rate": rate, "mean_return": 0.0, "q_mean": q}
                | {"mean_length": 90.0}
            ]

        return episodes, evals

    scale_oracle = run.group("robot8", "dqn", method="oracle", role="reference")
    _fake_group(run, scale_oracle, "sarl/Robot8-v0", *logs(0.9, 0.7))
    table2 = run.calibration_variant("robot8", None, "table2-lr")
    _fake_group(run, table2, "sarl/Robot8-v0", *logs(0.2, 1.2))
    text = _report(run)
    assert (
        "(measured: at this scale's settings oracle DQN's final success is 0.90 (passes) and "
        "its mean Q at the last evaluation 0.70 (largest seed 0.70), where no value on robot8 "
        "can exceed 1; with Table 2's learning rate of 5e-4 oracle DQN's final success is 0.20 "
        "(fails) and its mean Q at the last evaluation 1.20 (largest seed 1.20))"
    ) in text


@pytest.mark.usefixtures("fabricated_representations")
def test_the_continuous_section_compares_success_and_gates_on_the_decoder_r2(tmp_path):
    run = _scale_run("continuous", tmp_path)
    env = "robot-continuous"
    metrics = {"sarl": {"probe_r2": 0.6, "decoder_r2": 0.95}, "mdp-h": {"probe_r2": 0.55}}
    for method, values in metrics.items():
        _sidecar(run.representation(env, method, 0), {"metrics": values})
    success = {"td3-sarl": 0.9, "td3-raw-mdp-h": 0.4, "td3-oracle": 0.95, "sac-sarl": 0.95}

    def logs(rate):
        def episodes(seed):
            return [
                {"episode": k, "env_step": 3000 * (k + 1), "length": 50, "return": 0.0}
                | {"success": k < 10 * rate}
                for k in range(10)
            ]

        def evals(seed):
            return [{"env_step": 30_000, "mean_length": 40.0, "success_rate": rate}]

        return episodes, evals

    *td3_groups, sac = run.policy_groups()
    assert (sac.algo, sac.method) == ("sac", "sarl")
    for group in td3_groups:
        rate = success[f"{group.algo}-{group.method}"]
        _fake_group(run, group, "sarl/RobotContinuous-v0", *logs(rate))
    text = _report(run)
    assert "**Latent TD3 learns faster than TD3 on the raw actions: supported.**" in text
    assert "latent TD3 − TD3 on raw actions = +" in text  # higher success is better
    sac_line = "**Latent SAC learns faster than latent TD3, on the same representation: "
    assert (
        f"{sac_line}not decided yet.** Not finished yet: waiting for the chain "
        "`robot-continuous-sarl-s0` (`robot-continuous-sac-sarl` has 0 of 10 seeds)"
    ) in text
    _fake_group(run, sac, "sarl/RobotContinuous-v0", *logs(success["sac-sarl"]))
    text = _report(run)
    assert f"{sac_line}supported.** robot-continuous: mean success ratio" in text
    assert "latent SAC − latent TD3 = +" in text  # the higher success ratio
    # SAC and latent TD3 both train on sarl: mdp-h failing its diagnostics gates only the
    # comparison that reads it.
    _sidecar(run.representation(env, "mdp-h", 0), {"metrics": {"probe_r2": 0.3}})
    text = _report(run)
    assert (
        "**Latent TD3 learns faster than TD3 on the raw actions: not decided at this scale.**"
        in text
    )
    assert f"{sac_line}supported.**" in text
    _sidecar(run.representation(env, "sarl", 0), {"metrics": {"probe_r2": 0.6, "decoder_r2": 0.5}})
    text = _report(run)
    assert f"{sac_line}not decided at this scale" in text
    assert "decoder R² on robot-continuous is 0.50" in text


def _maze14_episodes(length: float):
    """Per seed, 20 successful maze14 training episodes of ``length`` (+ the seed) steps."""

    def episodes(seed):
        return [
            {"episode": k, "env_step": 300 * (k + 1), "length": length + seed, "return": 0.0}
            | {"success": True}
            for k in range(20)
        ]

    return episodes


def _maze14_evals(seed):
    return [{"env_step": 6000, "mean_length": 30.0, "success_rate": 1.0, "mean_return": 0.0}]


def _maze14_runs(run, lengths: dict[str, float]) -> None:
    """Fabricated maze14 run folders for the paper's td3 and dqn groups and the sensitivity
    groups (episode lengths from ``lengths`` by folder name, 70 otherwise), with passing
    representation metrics and an oracle that learns."""
    for method in ("sarl", "mdp-h"):
        for seed in range(run.repr_seeds("maze14", method)):
            _sidecar(
                run.representation("maze14", method, seed),
                {"metrics": {"probe_r2": 0.99, "action_accuracy": 1.0}},
            )

    made = [run.group("maze14", "td3"), run.group("maze14", "dqn")]
    made += [*run.sensitivity_groups("maze14"), run.oracle_group("maze14")]
    for group in made:
        length = lengths.get(run.policy_folder(group).name, 70.0)
        _fake_group(run, group, "sarl/Maze14-v0", _maze14_episodes(length), _maze14_evals)


@pytest.mark.usefixtures("fabricated_representations")
def test_the_sensitivity_section_names_the_settings_under_which_td3_is_faster(tmp_path):
    run = _scale_run("sensitivity", tmp_path)
    _maze14_runs(run, {"maze14-dqn-mdp-h": 40.0, "maze14-td3-sarl-sigma0.1": 20.0})
    text = _report(run).split("## Claim 2 sensitivity")[1].split("## Representations")[0]
    assert "**Verdict: TD3 converges faster than DQN under: td3 exploration_noise 0.1.**" in text
    rows = [line for line in text.splitlines() if line.startswith("| ") and "`" in line]
    assert len(rows) == 6  # the paper's settings and the five changed ones
    sigma = next(row for row in rows if row.startswith("| td3 exploration_noise 0.1 |"))
    assert "`maze14-td3-sarl-sigma0.1` | `maze14-dqn-mdp-h` | supported | -20.00" in sigma
    paper = next(row for row in rows if row.startswith("| the paper's"))
    assert "| contradicted | +30.00" in paper


@pytest.mark.usefixtures("fabricated_representations")
def test_the_sensitivity_verdict_says_when_the_contradiction_holds_everywhere(tmp_path):
    run = _scale_run("sensitivity", tmp_path)
    _maze14_runs(run, {"maze14-dqn-mdp-h": 40.0, "maze14-dqn-mdp-h-epsilon0.1": 45.0})
    text = _report(run).split("## Claim 2 sensitivity")[1].split("## Representations")[0]
    assert "The contradiction holds across all 6 settings: DQN is faster in each." in text
    _sidecar(run.representation("maze14", "sarl", 0), {"metrics": {"probe_r2": 0.2}})
    text = _report(run).split("## Claim 2 sensitivity")[1].split("## Representations")[0]
    assert "**not decided at this scale.** Inputs fail the diagnostics" in text


@pytest.mark.usefixtures("fabricated_representations")
def test_a_claim_whose_runs_are_unfinished_waits_for_them(tmp_path):
    """A long scale's report can be written while it runs: unfinished runs are named, not read."""
    from sarl_cli.checkpoint import sidecar_path

    run = _scale_run("sensitivity", tmp_path)
    _maze14_runs(run, {})
    last = run.seed_checkpoints(run.group("maze14", "dqn"))[-1]
    meta = json.loads(sidecar_path(last).read_text())
    meta["progress"]["complete"] = False
    meta["open_episode"] = {}  # as the batched engine leaves a seed it can resume
    sidecar_path(last).write_text(json.dumps(meta))
    verdict, evidence = comparisons.compare_on(run, "maze14")
    assert verdict == "not decided yet"
    assert evidence == (  # the chain that makes what is missing, and how far its group is
        "Not finished yet: waiting for the chain `maze14-mdp-h-s0` (`maze14-dqn-mdp-h` has 9 "
        "of 10 seeds); `sarl reproduce` runs it."
    )
    assert "**not decided yet.**" in _report(run).split("## Claim 2 sensitivity")[1]
    assert "| maze14-dqn-mdp-h | 9 of 10 finished |" in policy_rows(run, "maze14")


@pytest.mark.usefixtures("fabricated_representations")
def test_runs_made_with_other_settings_or_another_representation_are_not_read(tmp_path):
    """A scale resized (or a representation refitted) before its groups rerun: the finished
    old runs read as unfinished, so the report never tables them under the new headings. The
    count is by representation part: a stale seed voids the seeds that train on its
    representation seed (0, 3, 6, 9 on seed 0 of three), not the others."""
    from sarl_cli.checkpoint import load_checkpoint, save_checkpoint

    run = _scale_run("sensitivity", tmp_path)
    _maze14_runs(run, {})
    assert comparisons.compare_on(run, "maze14")[0] != "not decided yet"
    for last in run.seed_checkpoints(run.group("maze14", "dqn"))[-1:]:
        meta, state = load_checkpoint(last, "policy")  # sarl reads the .pt, not the sidecar
        meta["config"]["lr"] = 1e-3
        save_checkpoint(last, "policy", state, meta, True)
    verdict, evidence = comparisons.compare_on(run, "maze14")
    assert verdict == "not decided yet" and "`maze14-dqn-mdp-h` has 6 of 10 seeds" in evidence
    assert "| maze14-td3-sarl | 10 |" in "\n".join(policy_rows(run, "maze14"))
    run.representation("maze14", "sarl", 0).write_bytes(b"refitted")
    assert (  # each group's progress, and the chains that make what is missing
        "waiting for the chains `maze14-sarl-s0` and `maze14-mdp-h-s0` (`maze14-td3-sarl` and "
        "`maze14-dqn-mdp-h` have 6 of 10 seeds)"
    ) in comparisons.compare_on(run, "maze14")[1]
    run.representation("maze14", "sarl", 1).with_suffix(".pt.json").unlink()  # not made yet
    assert "| maze14-td3-sarl | 3 of 10 finished |" in policy_rows(run, "maze14")


def test_a_longer_oracle_run_shares_the_budget_runs_evaluation_grid(tmp_path):
    """The oracle's calibration run beyond the budget evaluates at the same steps as the
    budget's runs, so its curve extends theirs; it gets a folder of its own."""
    run = _scale_run("smoke", tmp_path)
    (longer,) = [g for g in run.policy_groups("robot3") if g.role == "curve"]
    (budget,) = [
        g for g in run.policy_groups("robot3") if g.role == "reference" and g.method == "oracle"
    ]
    assert run.policy_folder(longer) != run.policy_folder(budget)
    long_config, budget_config = run.policy_config(longer), run.policy_config(budget)
    assert long_config.steps == 400 and budget_config.steps == 200
    assert long_config.eval_every == budget_config.eval_every
    assert not [g for g in run.policy_groups("maze14") if g.role == "curve"]
    with_distractors = {g.algo for g in run.policy_groups("maze5-distractors") if g.distractors}
    assert with_distractors == {"td3", "plan"}


def test_collect_fixture_is_the_recipe_the_check_reads(tmp_path):
    out = tmp_path / "m.zarr"
    collect(resolve_env("maze6"), CollectConfig(n_samples=50, seed=3), out)
    assert dataset_up_to_date(out, "sarl/Maze6-v0", 50, seed=3)
    assert not dataset_up_to_date(out, "sarl/Maze6-v0", 50, seed=0)


# --- code provenance ---------------------------------------------------------------------------
def test_the_report_names_the_code_behind_its_artifacts_and_flags_other_code(tmp_path):
    from sarl_cli.experiments.census import standing_lines
    from sarl_cli.provenance import code_version, describe_code, module_digests

    run = _scale_run("smoke", tmp_path)
    ours, theirs = run.representation("maze6", "sarl", 0), run.representation("maze6", "jsae", 0)
    old, alike = run.representation("maze6", "d-mdp", 0), run.representation("maze6", "mdp-h", 0)
    _sidecar(ours, {"code": code_version(), "metrics": {}})
    ran = {"provenance.py": module_digests()["provenance.py"], "errors.py": "0" * 16}
    theirs_code = {"sarl_version": "0.0", "sources_sha256": "sha256:" + "ab" * 32, "modules": ran}
    _sidecar(theirs, {"code": theirs_code, "metrics": {}})
    alike_code = {**theirs_code, "sources_sha256": "sha256:" + "cd" * 32}
    _sidecar(alike, {"code": {**alike_code, "modules": module_digests()}, "metrics": {}})
    _sidecar(old, {"metrics": {}})  # from before artifacts recorded their code
    text = _report(run)  # the report states the versions, which never change with HEAD
    assert f"- `{describe_code(code_version())}`: 1" in text
    assert (
        "- `sarl 0.0, sources abababababab`: 1" in text and "were made by 4 code versions" in text
    )
    assert "--refit-other-code" in text and "(this code)" not in text
    standing = "\n".join(standing_lines(run))  # how each stands to HEAD: on the console
    assert f"{describe_code(code_version())} (this code): 1" in standing
    assert (
        "sources abababababab (other code: changed among the modules it ran: errors.py): 1"
        in standing
    )
    assert f"sources cdcdcdcdcdcd (equivalent: the {len(module_digests())} modules" in standing
    assert "not recorded (made before sarl recorded its code) (other code: its code" in standing
    (listed,) = [line for line in standing.splitlines() if "made by other code:" in line]
    assert "maze6-jsae-s0.pt" in listed and "maze6-d-mdp-s0.pt" in listed
    assert "maze6-mdp-h-s0.pt" not in listed and "maze6-sarl-s0.pt" not in listed


def test_refit_other_code_redoes_only_what_other_code_made(tmp_path, monkeypatch):
    from sarl_cli.provenance import code_version

    run = _scale_run("smoke", tmp_path)
    ours, theirs = run.representation("maze6", "sarl", 0), run.representation("maze6", "jsae", 0)
    _sidecar(ours, {"code": code_version()})
    # other sources, and neither modules nor a commit to show them equivalent
    other = {"sarl_version": code_version()["sarl_version"], "sources_sha256": "sha256:00"}
    _sidecar(theirs, {"code": other})
    monkeypatch.setattr(Experiment, "repr_up_to_date", lambda self, env, method, seed: True)
    reusing, refitting = Commands(run, Execution()), Commands(run, Execution(refit_other_code=True))
    assert reusing.fit_repr("maze6", "jsae", 0) == (None, False)  # the default reuses
    assert refitting.fit_repr("maze6", "sarl", 0) == (None, False)  # made by this code
    command, refit = refitting.fit_repr("maze6", "jsae", 0)
    assert refit and command[:3] == ["fit-repr", "--method", "jsae"]


def _fake_group(run, group, env_id: str, episodes, evals) -> None:
    """:func:`_fake_run` of one of ``run``'s groups, on its current settings and (stand-in
    files for) its representations, policy seed k on representation k mod their number, so
    the report counts its seeds as finished."""
    from sarl_cli.checkpoint import file_sha256

    reps = [run.representation(group.env, group.method, r) for r, _ in run.seed_parts(group)]
    for rep in reps:
        if not rep.exists():
            _sidecar(rep, {"metrics": {}})  # with fabricated_representations, it counts as made
    folder, seeds = run.policy_folder(group), run.scale.policy_seeds
    config = run.policy_config(group)
    shas = [file_sha256(rep) for rep in reps]
    _fake_run(folder, env_id, group.algo, episodes, evals, seeds, config,
              lambda seed: shas[seed % len(shas)])  # fmt: skip


@pytest.fixture
def fabricated_representations(monkeypatch):
    """Representations count as made where their sidecar exists (the fabricated ones carry
    only their metrics, not a dataset to be up to date with)."""

    def made(run, env, method, seed):
        return run.representation(env, method, seed).with_suffix(".pt.json").exists()

    monkeypatch.setattr(Experiment, "repr_up_to_date", made)


def _fake_run(
    folder: Path,
    env_id: str,
    algo: str,
    episodes,
    evals,
    seeds: int = 3,
    config: PolicyConfig | None = None,
    rep_sha=lambda seed: "0",
) -> None:
    """A run folder as fit-policy writes it: per seed, ``episodes(seed)`` and ``evals(seed)``
    as its logs, and a complete checkpoint (of ``config`` on a representation of ``rep_sha``,
    where given)."""
    from sarl_cli.checkpoint import save_checkpoint
    from sarl_cli.policy.run_folder import CHECKPOINT, EPISODES, EVALS, seed_folder

    for seed in range(seeds):
        path = seed_folder(folder, seed)
        path.mkdir(parents=True)
        logs = {EPISODES: episodes(seed), EVALS: evals(seed)}
        for name, records in logs.items():
            (path / name).write_text("".join(json.dumps(r) + "\n" for r in records))
        steps = max(e["env_step"] for e in logs[EPISODES])
        config_of_seed = (config or PolicyConfig(algo=algo, steps=steps)).replace(seed=seed)
        meta = {
            "algo": algo,
            "config": config_of_seed.to_dict(),
            "env_id": env_id,
            "env_kwargs": {},
            "seed": seed,
            "n_actions": 3,
            "latent_dim": 6,
            "inputs": {
                "representation": {"path": "r.pt", "sha256": rep_sha(seed), "method": "oracle"}
            },
            "progress": {
                "env_step": steps,
                "episodes": len(logs[EPISODES]),
                "episode_lines": len(logs[EPISODES]),
                "eval_lines": len(logs[EVALS]),
                "complete": True,
            },
            "rng": {},
        }
        save_checkpoint(path / CHECKPOINT, "policy", {}, meta, False)


def _acrobot_like_run(folder: Path, seeds: int = 3) -> None:
    """A run folder for an env with no success signal (Acrobot-v1: returns of -1 per step, no
    info["is_success"]), so no evaluation has a success_rate."""

    def episodes(seed):
        return [
            {"episode": k, "env_step": 100 * (k + 1), "length": 100, "return": -100.0 + seed}
            | {"success": None}
            for k in range(4)
        ]

    def evals(seed):
        return [
            {
                "env_step": 200 * (k + 1),
                "mean_length": 300.0 - 100 * k - seed,
                "mean_return": -299.0 + 100 * k + seed,
            }
            for k in range(2)
        ]

    _fake_run(folder, "Acrobot-v1", "dqn", episodes, evals, seeds)


def test_the_report_tables_an_env_without_success_by_return_and_length(tmp_path):
    folder = tmp_path / "Acrobot-v1-dqn-oracle"
    _acrobot_like_run(folder)
    header, _, row = run_folder_rows([folder])
    assert "final episode length" in header and "*return*" in header
    cells = [cell.strip() for cell in row.strip("|").split("|")]
    assert cells[:2] == ["Acrobot-v1-dqn-oracle", "3"]
    assert cells[2].startswith("*-198.00*")  # mean final return over the seeds (-199, -198, -197)
    assert cells[3] == "*-198.00*"  # best 3 of 3
    assert cells[4] == "199.00" and cells[5] == "–"  # mean final length; no shortest path
    assert cells[6].startswith("-99.00")  # the training episodes' mean return


def test_a_half_written_store_or_old_sidecar_reads_as_not_up_to_date(tmp_path):
    """A report written while a scale runs meets half-written stores and checkpoints of older
    formats: each representation reads as not made, never as an error."""
    run = _scale_run("robot", tmp_path)
    assert not run.repr_up_to_date("robot8", "sarl", 0)  # nothing at all
    run.dataset("robot8").mkdir(parents=True)
    (run.dataset("robot8") / "zarr.json").write_text("{not json")
    _sidecar(run.representation("robot8", "sarl", 0), {"config": {"method": "sarl"}})
    assert not run.repr_up_to_date("robot8", "sarl", 0)
    assert run.part_state(run.group("robot8", "td3"), 0) == "restart"


def test_the_header_says_what_the_report_is_rendered_from_and_what_it_waits_for(tmp_path):
    """The header names the command that renders the report, what its numbers are read from
    and the chains it waits for, and nothing of the machine or the day it is rendered on."""
    run = _scale_run("robot", tmp_path)
    lines = _report(run).splitlines()
    assert lines[1] == "<!-- sarl records:  -->"  # no chain finished
    assert lines[3].startswith("**Status: unfinished.** 0 of ")
    assert "waiting for `robot8-sarl-s0`" in lines[3] and "--budget MINUTES" in lines[3]
    assert "The scale stands on 10 policy seeds per group" in lines[3]
    assert lines[5] == "## The paper's claims"  # the verdicts come first
    made = lines.index("## How this report was made")
    rendered = lines[made + 2]
    assert rendered.startswith(
        "Rendered by `sarl reproduce --scale robot --report-only` from the artifacts in the "
        "work folder: every number below is read from them (the reasons quoted for the scale's "
        "deviations from the paper excepted)."
    )
    measured = (
        "measured so far (0 of 19 chains), summed over the commands that made what is recorded "
        "(each command's wall time, summed: chains run at once overlap): no command has"
    )
    assert f"The scale's cost: {run.scale.cost}; {measured}" in rendered
    assert "Machines:" not in rendered  # no machine
    assert not re.search(r"\b20\d\d-\d\d-\d\d", rendered)  # no date


@pytest.mark.usefixtures("fabricated_representations")
def test_a_verdict_on_robot8_says_whether_it_depends_on_its_evaluation_protocol(tmp_path):
    """Claim 5 gets a verdict only with its inputs passing; beside it, from the oracle's greedy
    calibration variant, whether the verdict would read the same under Table 2's greedy
    evaluations, and the caveat of the ε-greedy protocol chosen after the greedy one failed.
    robot3, evaluated greedily, says nothing of it."""
    run = _scale_run("robot", tmp_path)
    passing = {"sarl": {"probe_r2": 0.67, "action_accuracy": 1.0}, "mdp-h": {"probe_r2": 0.69}}

    def logs(rate, steps):
        def episodes(seed):
            return [
                {"episode": k, "env_step": steps // 10 * (k + 1), "length": 50, "return": 0.0}
                | {"success": k < 10 * rate}
                for k in range(10)
            ]

        def evals(seed):
            return [{"env_step": steps, "success_rate": rate, "mean_return": 0.0, "q_mean": 0.7}]

        return episodes, evals

    for env, env_id in (("robot8", "sarl/Robot8-v0"), ("robot3", "sarl/Robot3-v0")):
        for method, values in passing.items():
            for seed in range(run.repr_seeds(env, method)):
                _sidecar(run.representation(env, method, seed), {"metrics": values})
        steps = run.scale.plan(env).policy_steps
        for group, rate in ((run.group(env, "td3"), 0.3), (run.group(env, "dqn"), 0.6)):
            _fake_group(run, group, env_id, *logs(rate, steps))
        oracle = run.group(env, "dqn", method="oracle", role="reference")
        _fake_group(run, oracle, env_id, *logs(0.9, steps))
    table2, tuned = (g for g in run.policy_groups("robot8") if g.role == "tuning")
    assert "not decided yet" in comparisons.compare_on(run, "robot8")[0]  # the pairings wait
    steps = run.scale.plan("robot8").policy_steps
    _fake_group(run, table2, "sarl/Robot8-v0", *logs(0.6, steps))
    _fake_group(run, tuned, "sarl/Robot8-v0", *logs(0.3, steps))

    verdict, text = comparisons.compare_on(run, "robot8")
    assert verdict == "contradicted"
    assert text.startswith("At Table 2's setting (lr 0.0005 for both): robot8:")
    assert "At the tuned setting (lr 0.0001 for both): robot8:" in text
    assert "Both settings agree." in text
    assert (  # each representation seed's share of the policy seeds, both sides
        "By representation seed, the mean over training of TD3 on sarl's seeds 0, 1, 2: 0.33, "
        "0.33, 0.33; DQN on mdp-h's seeds 0, 1, 2: 0.67, 0.67, 0.67." in text
    )
    assert "On the evaluations over training: mean evaluation success, TD3 − DQN = -0.30" in text
    assert (
        "Whether it depends on the ε = 0.05 evaluations waits for the chain `robot8-oracle-s0` "
        "(`robot8-dqn-oracle-greedy` has 0 of 10 seeds)."
    ) in text
    assert "Note: the ε-greedy evaluations the header names were chosen after the greedy" in text
    greedy = run.calibration_variant("robot8", None, "greedy")
    assert dict(run.settings(greedy)) == {"lr": 1e-4, "eval_epsilon": 0.0}  # only its protocol
    _fake_group(run, greedy, "sarl/Robot8-v0", *logs(0.7, steps))
    verdict, text = comparisons.compare_on(run, "robot8")
    assert verdict == "contradicted"
    assert (
        "Under greedy evaluations (Table 2's protocol) oracle DQN's final success on robot8 is "
        "0.70: its calibration fails there, and this claim would read not decided at this "
        "scale: the verdict depends on the ε = 0.05 evaluations." in text
    )
    shutil.rmtree(run.policy_folder(greedy))
    _fake_group(run, greedy, "sarl/Robot8-v0", *logs(0.9, steps))
    text = comparisons.compare_on(run, "robot8")[1]
    assert (
        "its calibration passes there, and the verdict would read the same (contradicted)" in text
    )
    shutil.rmtree(run.policy_folder(tuned))
    _fake_group(run, tuned, "sarl/Robot8-v0", *logs(0.6, steps))
    verdict, text = comparisons.compare_on(run, "robot8")
    assert verdict.startswith("contradicted at Table 2's setting (lr 0.0005 for both); not shown")
    assert "The two settings disagree." in text
    verdict, text = comparisons.compare_on(run, "robot3")
    assert verdict == "contradicted" and "Note:" not in text and "greedy" not in text
    assert run.calibration_variant("robot3", None, "greedy") not in run.policy_groups()

    oracle = run.group("robot8", "dqn", method="oracle", role="reference")
    shutil.rmtree(run.policy_folder(oracle))
    _fake_group(run, oracle, "sarl/Robot8-v0", *logs(0.5, run.scale.plan("robot8").policy_steps))
    verdict, text = comparisons.compare_on(run, "robot8")
    assert verdict == "not decided at this scale"  # the ε-greedy calibration fails; greedy passes
    assert (
        "its calibration passes there, and this claim would read contradicted at Table 2's "
        "setting (lr 0.0005 for both); not shown at the tuned setting (lr 0.0001 for both): the "
        "verdict depends on the ε = 0.05 evaluations." in text
    )


TINY_SCALE = """
cost = "about a minute on 2 CPU cores"
policy_seeds = 1
evals_per_run = 1
eval_episodes = 1

[env.maze6]
samples = 200
epochs = 1
repr_seeds = 1
policy_steps = 100
groups = ["paper"]
"""


def tiny_scale(folder: Path) -> Path:
    """A scale of a user's own: maze6's paper groups, one seed of 100 steps (8 tasks: the
    dataset, four fits with the references, three policy groups)."""
    path = folder / "tiny.toml"
    path.write_text(TINY_SCALE)
    return path


def test_the_task_graph_puts_every_task_after_its_inputs(tmp_path):
    for name in scale_names():
        run = _scale_run(name, tmp_path / name)
        tasks = build_tasks(run, Execution())
        seen = set()
        for task in tasks:
            assert set(task.deps) <= seen, task.name
            seen.add(task.name)
        assert len(seen) == len(tasks)  # one task per artifact
    smoke = build_tasks(_scale_run("smoke", tmp_path / "s"), Execution())
    kinds = [t.kind for t in smoke]
    counts = {kind: kinds.count(kind) for kind in dict.fromkeys(kinds)}
    # maze6's 5 methods × 2 seeds, the policies' split over them (seeds 0, 2 and 1), and
    # the controls on maze14
    assert counts == {"collect": 5, "fit-repr": 34, "fit-policy": 39}
    run = _scale_run("smoke", tmp_path / "s")
    chains = build_chains(run, smoke)
    assert len(chains) == 34  # one per fit
    in_chains = [t.name for c in chains for t in c.policy_tasks]
    assert sorted(in_chains) == sorted(t.name for t in smoke if t.kind == "fit-policy")
    for chain in chains:  # its dataset, its fit, then the policies that read that fit alone
        collect, fit, *policies = chain.tasks
        assert (collect.kind, fit.kind, fit.name) == (
            "collect",
            "fit-repr",
            f"fit-repr {chain.name}",
        )
        assert all(p.deps == (fit.name,) for p in policies)


@pytest.mark.slow
def test_two_jobs_run_a_scale_and_a_rerun_runs_nothing(tmp_path):
    """`--jobs 2` brings a user's scale file up to date from a fresh folder, two chains at
    once, each task logging to logs/; the rerun finds every chain recorded and keeps the
    report as it was (about 45 s on 2 cores: eight subprocesses, each importing torch)."""
    scale = tiny_scale(tmp_path)
    args = ["reproduce", "--scale", str(scale), "--jobs", "2", "--device", "cpu"]
    args += ["--work", str(tmp_path / "work"), "--workers", "1"]
    hook = f'echo "$SARL_CHAIN" >> {tmp_path / "recorded.txt"}'
    first = CliRunner().invoke(app, [*args, "--on-record", hook])
    assert first.exit_code == 0, first.output
    assert "4 chains ran and were recorded" in first.output
    recorded = (tmp_path / "recorded.txt").read_text().split()
    written = (tmp_path / "work" / "records").rglob("*.json.gz")
    assert sorted(recorded) == sorted(path.name.removesuffix(".json.gz") for path in written)
    report = tmp_path / "work" / "RESULTS.md"
    text = report.read_text()
    assert "| maze6-td3-sarl | 1 |" in text and (tmp_path / "work" / "figures").is_dir()
    # one command per task; every task but the collection (run first, in the open) logs
    assert len((tmp_path / "work" / "commands.log").read_text().splitlines()) == 8
    assert len(list((tmp_path / "work" / "logs").iterdir())) == 7
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0 and "4 of 4 chains are recorded; 0 to run" in again.output
    assert report.read_text() == text


def test_a_failing_task_stops_the_graph_and_says_which(tmp_path, monkeypatch):
    """A task whose command fails ends the run in one line; what depends on it never starts."""
    from sarl_cli.experiments import tasks as tasks_module

    def broken_collect(self, env):
        return ["collect", "--env", "no-such-env", "--out", str(tmp_path / "x.zarr")], False

    monkeypatch.setattr(tasks_module.Commands, "collect", broken_collect)
    args = ["reproduce", "--scale", str(tiny_scale(tmp_path)), "--work", str(tmp_path / "w")]
    result = CliRunner().invoke(app, [*args, "--device", "cpu"])
    assert result.exit_code != 0
    assert "stopped: `sarl collect --env no-such-env" in result.output
    assert not (tmp_path / "w" / "runs").exists() and not (tmp_path / "w" / "RESULTS.md").exists()


def test_policy_seeds_spread_over_the_representation_seeds(tmp_path, monkeypatch):
    """On an env with three representation seeds, policy seed k of a learned method's group
    trains on representation k mod 3, each share one `fit-policy --seed-list` task after its
    own representation; the references keep one representation and one task."""
    run = _scale_run("decisive", tmp_path)
    td3 = run.group("maze14", "td3")
    assert run.seed_parts(td3) == [(0, [0, 3, 6, 9]), (1, [1, 4, 7]), (2, [2, 5, 8])]
    assert run.seed_parts(run.oracle_group("maze14")) == [(0, list(range(10)))]
    tasks = _policy_tasks(run, monkeypatch)
    shares = [(seed, c) for g, seed, c in tasks if g == td3]
    assert [seed for seed, _ in shares] == [0, 1, 2]
    for seed, command in shares:
        assert command[command.index("--repr") + 1].endswith(f"maze14-sarl-s{seed}.pt")
        assert command[command.index("--seed-list") + 1] == ",".join(
            map(str, dict(run.seed_parts(td3))[seed])
        )
    (oracle,) = [c for g, _, c in tasks if g == run.oracle_group("maze14")]
    assert "--seeds" in oracle and "--seed-list" not in oracle
    assert ("maze14", "mdp-h", 2) in run.repr_jobs() and (
        "robot3",
        "sarl",
        1,
    ) not in run.repr_jobs()
    robot = _scale_run("robot", tmp_path / "robot")
    assert [robot.repr_seeds("robot8", m) for m in ("sarl", "mdp-h", "d-mdp", "jsae")] == [
        3,
        3,
        1,
        1,
    ]


def test_fit_policy_runs_the_seeds_a_seed_list_names(tiny_policy_setup, tmp_path):
    out = tmp_path / "run"
    args = ["fit-policy", "--algo", "dqn", "--repr", str(tiny_policy_setup["mdp-h"])]
    args += ["--steps", "100", "--eval-every", "100", "--set", "start_steps=50", "--out", str(out)]
    result = CliRunner().invoke(app, [*args, "--seed-list", "1,3", "--device", "cpu"])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.glob("seed-*")) == ["seed-1", "seed-3"]
    for bad, message in (("1,x", "non-negative integers"), ("2,2", "names a seed twice")):
        result = CliRunner().invoke(app, [*args, "--seed-list", bad, "--force"])
        assert result.exit_code != 0 and message in result.output
    result = CliRunner().invoke(app, [*args, "--seed-list", "1", "--seeds", "2"])
    assert result.exit_code != 0 and "give one of" in result.output


def test_the_two_level_bootstrap_counts_the_representations_as_the_noise_they_are():
    """Policy seeds of three representations that disagree: resampling the representations
    first widens the interval, which the one-level bootstrap reads as ten independent seeds;
    with one representation the two are the same draw."""
    import numpy as np

    from sarl_cli.experiments.stats import bootstrap_means, interval

    values = np.array([0.0, 1.0, 2.0] * 3 + [0.0])  # seed k from representation k mod 3
    flat = interval(values, np.random.default_rng(0))
    nested = interval(values, np.random.default_rng(0), parts=3)
    assert nested[1] - nested[0] > 1.5 * (flat[1] - flat[0])
    same = [bootstrap_means(values, np.random.default_rng(5), parts=1) for _ in range(2)]
    assert np.array_equal(*same)


def test_a_paired_difference_cancels_what_the_paired_seeds_share():
    """Seed k with distractors against seed k without (one representation, policy seed and
    set of starts): a shift common to every pair is read exactly, where resampling the two
    groups apart lets the seeds' spread swamp it."""
    import numpy as np

    from sarl_cli.experiments.stats import difference, paired_difference

    base = np.random.default_rng(0).uniform(0.0, 1.0, 12)
    change, low, high = paired_difference(base + 0.05, base, np.random.default_rng(1), parts=3)
    assert (change, low, high) == pytest.approx((0.05, 0.05, 0.05))
    _, apart_low, apart_high = difference(base + 0.05, base, np.random.default_rng(1), parts=(3, 3))
    assert apart_low < 0 < apart_high


@pytest.mark.parametrize(
    "intervals, verdict",
    [
        ([(-0.05, 0.30), (-0.09, 0.10)], "supported"),
        ([(-0.05, 0.30), (-0.50, -0.20)], "not supported"),
        ([(-0.30, 0.44), (-0.40, 0.13)], "not shown"),  # the decisive scale's reading
        ([], "not shown"),  # a scale without unseen distractors reads nothing
    ],
)
def test_claim_3_reads_the_intervals_of_the_change_not_its_means(intervals, verdict):
    from sarl_cli.experiments.claims import robustness_verdict

    assert robustness_verdict(intervals, margin=0.1) == verdict


@pytest.mark.usefixtures("fabricated_representations")
def test_the_controls_say_what_a_contradiction_is_made_of(tmp_path):
    """DQN on sarl against DQN on mdp-h (the state space), TD3 against DQN on the oracle (the
    action space) and the evaluations beside the training episodes (exploration), side by
    side in their own section."""
    run = _scale_run("sensitivity", tmp_path)
    _maze14_runs(run, {"maze14-dqn-mdp-h": 40.0, "maze14-dqn-sarl": 42.0, "maze14-td3-oracle": 20})
    dqn_sarl, td3_oracle = (g for g in run.policy_groups("maze14") if g.role == "control")
    text = section(_report(run), CONTROLS_SECTION)
    assert "`maze14-dqn-sarl`" in text and "not finished yet" in text.lower()

    _fake_group(run, dqn_sarl, "sarl/Maze14-v0", _maze14_episodes(42.0), _maze14_evals)
    _fake_group(run, td3_oracle, "sarl/Maze14-v0", _maze14_episodes(20.0), _maze14_evals)
    lines = section(_report(run), CONTROLS_SECTION)
    assert "- maze14, state space (not shown): maze14: mean steps per episode" in lines
    assert "DQN on sarl − DQN on mdp-h = +2.00" in lines
    assert "- maze14, action space (supported): " in lines
    assert "TD3 on the oracle − DQN on the oracle = -50.00" in lines
    assert "- maze14, exploration: " in lines and "(contradicted)" in lines
    assert "On the evaluations over training: mean evaluation episode length" in lines
    assert "diagnostics fail" not in lines

    for seed in range(run.repr_seeds("maze14", "sarl")):
        metrics = {"probe_r2": 0.99, "action_accuracy": 0.5}
        _sidecar(run.representation("maze14", "sarl", seed), {"metrics": metrics})
    lines = section(_report(run), CONTROLS_SECTION)
    assert "- maze14: the claims' diagnostics fail on these inputs, so the lines above" in lines
    assert "not the parts of a verdict: sarl's action accuracy on maze14 is 0.50" in lines


@pytest.mark.usefixtures("fabricated_representations")
def test_a_comparison_shows_each_representation_seeds_share_of_the_policy_seeds(tmp_path):
    """Policy seeds 0, 3, 6 and 9 train on sarl's seed 0: when only they do badly, the
    breakdown by representation seed shows it is that fit's."""
    import re

    run = _scale_run("robot", tmp_path)
    steps = run.scale.plan("robot3").policy_steps

    def episodes(rate_of):
        def make(seed):
            return [
                {"episode": k, "env_step": steps // 10 * (k + 1), "length": 50, "return": 0.0}
                | {"success": k < 10 * rate_of(seed)}
                for k in range(10)
            ]

        return make

    def evals(seed):
        return [{"env_step": steps, "success_rate": 0.5, "mean_return": 0.0}]

    td3, dqn = run.group("robot3", "td3"), run.group("robot3", "dqn")
    _fake_group(run, td3, "sarl/Robot3-v0", episodes(lambda k: 0.1 if k % 3 == 0 else 0.7), evals)
    _fake_group(run, dqn, "sarl/Robot3-v0", episodes(lambda k: 0.5), evals)
    text = comparisons.per_representation_seed(run, td3, dqn)
    found = re.search(r"TD3 on sarl's seeds 0, 1, 2: ([\d.]+), ([\d.]+), ([\d.]+); DQN on mdp-h's "
                      r"seeds 0, 1, 2: ([\d.]+), ([\d.]+), ([\d.]+)\.$", text)  # fmt: skip
    assert found, text
    first, second, third, *dqn_means = map(float, found.groups())
    assert first < second == third and len(set(dqn_means)) == 1
    oracle = run.oracle_group("robot3")
    assert comparisons.per_representation_seed(run, oracle, oracle) == ""  # one seed each


def test_the_action_space_control_sets_td3_on_the_oracle_beside_dqn_at_its_learning_rate(tmp_path):
    """On robot8 the scale's oracle DQN trains at 1e-4 (a deviation), TD3 on the oracle at
    Table 2's 5e-4: the control reads the oracle's calibration variant at 5e-4 instead; robot3
    has no deviation and reads the scale's oracle."""
    run = _scale_run("robot", tmp_path)
    for env in ("robot8", "robot3"):
        td3_oracle = next(
            g for g in run.policy_groups(env) if g.algo == "td3" and g.role == "control"
        )
        lr = run.policy_config(td3_oracle).lr
        group, name = comparisons.oracle_like(run, env, lr)
        assert run.policy_config(group).lr == lr == 5e-4
        expected = run.calibration_variant(env, None, "table2-lr") if env == "robot8" else None
        assert group == (expected or run.oracle_group(env))
        assert name == (
            "DQN on the oracle at Table 2's learning rate" if expected else "DQN on the oracle"
        )


@pytest.mark.usefixtures("fabricated_representations")
def test_claim_3_reads_tds_success_on_each_representation_seed_beside_its_accuracy(tmp_path):
    """Policy seed k trains on representation k mod 3: the verdict's evidence shows whether
    a low mean success is one undertrained fit's, and the gate names that fit."""
    run = _scale_run("decisive", tmp_path)
    env, env_id = "maze5-distractors", "sarl/Maze5Distractors-v0"
    accuracy = [1.0, 1.0, 0.733]
    for seed in range(3):
        metrics = {"probe_r2": 0.99, "action_accuracy": accuracy[seed]}
        _sidecar(run.representation(env, "sarl", seed), {"metrics": metrics})

    def episodes(seed):
        return [
            {"episode": k, "env_step": 150 * (k + 1), "length": 20, "return": 0.0, "success": 1}
            for k in range(20)
        ]

    def evals(rate_of_seed):
        return lambda seed: [
            {"env_step": 3000, "mean_length": 10.0, "mean_return": 0.0}
            | {"success_rate": rate_of_seed(seed)}
        ]

    for n in run.scale.plan(env).unseen_distractors:  # repr seed 2 fails, the others succeed
        group = run.group(env, "td3", n)
        _fake_group(run, group, env_id, episodes, evals(lambda seed: float(seed % 3 != 2)))
    _fake_group(run, run.oracle_group(env, 0), env_id, episodes, evals(lambda seed: 1.0))
    claim = next(c for c in CLAIMS if c.number == 3)
    verdict, evidence = claim.decide(run, claim)
    assert verdict == "not decided at this scale", verdict
    assert "action accuracy on maze5-distractors is 0.91 (< 0.99; seed 2 at 0.73 fails)" in evidence
    assert (
        "By representation seed, TD3's mean final success at 0, 1, 2, 3 distractors: "
        "representation seed 0 (action accuracy 1.00): 1.00, 1.00, 1.00, 1.00; representation "
        "seed 1 (action accuracy 1.00): 1.00, 1.00, 1.00, 1.00; representation seed 2 (action "
        "accuracy 0.73): 0.00, 0.00, 0.00, 0.00."
    ) in evidence


def test_an_interrupted_group_resumes_and_a_stale_one_restarts(tmp_path, monkeypatch):
    """What the graph runs for a policy task follows sarl's rule for its seeds: nothing when
    done, `--resume` for an interrupted share, `--force` for a stale one."""
    run = _scale_run("decisive", tmp_path)
    task = next(t for t in build_tasks(run, Execution()) if t.kind == "fit-policy")
    decide = Commands(run, Execution())
    for state, expected in (("done", None), ("resume", "--resume"), ("restart", "--force")):
        monkeypatch.setattr(Experiment, "part_state", lambda self, g, r, s=state: s)
        command, _ = decide(task)
        assert (command if command is None else command[-1]) == expected


def test_an_interrupted_fit_resumes_and_its_log_keeps_every_run_since_its_fresh_start(
    tmp_path, monkeypatch
):
    """A fit with epochs kept in its partial fit runs `--resume --force`, one without runs
    `--force` alone; so the chain's logged commands are the fresh start and every resume
    after it (its cost counts each slice), and a later fresh start drops them."""
    from sarl_cli.experiments.chains import logged_commands
    from sarl_cli.experiments.cost import LOG

    run = _scale_run("robot", tmp_path)
    task = next(t for t in build_tasks(run, Execution()) if t.kind == "fit-repr")
    chain = next(c for c in build_chains(run, build_tasks(run, Execution())) if task in c.tasks)
    decide = Commands(run, Execution())
    monkeypatch.setattr(Experiment, "repr_up_to_date", lambda self, *target: False)
    lines = []
    for kept in (0, 7, 0, 12):
        monkeypatch.setattr(Experiment, "repr_epochs_done", lambda self, *t, kept=kept: kept)
        command = decide(task)[0]
        assert ("--resume" in command) == (kept > 0) and command[-1] == "--force"
        lines.append(f"sarl {' '.join(command)}  # {100 + kept} s, {200 + kept} cpu s, on a CPU")
    (tmp_path / LOG).write_text("\n".join(lines) + "\n")
    mine = [e for e in logged_commands(run, chain) if e["command"].split()[1] == "fit-repr"]
    assert [e["wall_s"] for e in mine] == [100, 112]  # the second fresh start and its resume


def test_fits_side_by_side_share_the_cores_and_say_so_in_their_commands(tmp_path, monkeypatch):
    """Local jobs split the machine's cores between the fits they run at once (two fits of
    torch's default threads each wait on each other's threads); a chain alone, or on Ray,
    leaves torch its default, and an explicit --fit-threads stands."""
    from sarl_cli.experiments import driver

    monkeypatch.setattr(driver.os, "sched_getaffinity", lambda pid: set(range(16)), raising=False)
    assert [driver.threads_per_fit(jobs, "local") for jobs in (1, 2, 3, 32)] == [None, 8, 5, 1]
    assert driver.threads_per_fit(4, "ray") is None
    two_jobs = driver.Request("robot", jobs=2)
    assert driver.execution_for(two_jobs, chains=15).fit_threads == 8
    assert driver.execution_for(two_jobs, chains=1).fit_threads is None  # the last chain alone
    chosen = driver.Request("robot", jobs=2, execution=Execution(fit_threads=3))
    assert driver.execution_for(chosen, chains=15).fit_threads == 3
    run = _scale_run("robot", tmp_path)
    task = next(t for t in build_tasks(run, Execution()) if t.kind == "fit-repr")
    monkeypatch.setattr(Experiment, "repr_up_to_date", lambda self, *target: False)
    command = Commands(run, Execution(fit_threads=8))(task)[0]
    assert command[command.index("--threads") + 1] == "8"
    assert "--threads" not in Commands(run, Execution())(task)[0]


def test_policy_groups_side_by_side_take_a_worker_per_core_they_get(tmp_path, monkeypatch):
    """Local jobs give each policy group at most two worker processes and no more than its
    share of the cores (two groups of two on 2 cores would be four processes taking turns);
    Ray's groups keep two, and an explicit --workers stands."""
    from sarl_cli.experiments import driver

    cores = {"count": 2}
    monkeypatch.setattr(
        driver.os, "sched_getaffinity", lambda pid: set(range(cores["count"])), raising=False
    )
    assert [driver.workers_per_group(jobs, "local") for jobs in (1, 2, 3)] == [2, 1, 1]
    cores["count"] = 16
    assert [driver.workers_per_group(jobs, "local") for jobs in (1, 2, 8, 16)] == [2, 2, 2, 1]
    assert driver.workers_per_group(4, "ray") is None
    cores["count"] = 2
    two_jobs = driver.Request("robot", jobs=2)
    assert driver.execution_for(two_jobs, chains=15).workers == 1
    assert driver.execution_for(two_jobs, chains=1).workers == 2  # the last chain alone
    chosen = driver.Request("robot", jobs=2, execution=Execution(workers=3))
    assert driver.execution_for(chosen, chains=15).workers == 3
    run = _scale_run("robot", tmp_path)
    (task, *_) = [t for t in build_tasks(run, Execution()) if t.kind == "fit-policy"]
    assert task.cpus == 2  # what a Ray task reserves where nothing chose
    for execution, workers in ((Execution(), "2"), (driver.execution_for(two_jobs, 15), "1")):
        command = Commands(run, execution)(task)[0]
        assert command[command.index("--workers") + 1] == workers


def test_the_policies_run_before_the_fits_only_the_comparison_reads(tmp_path):
    """In a scale's task order each task follows its inputs, and every policy comes before the
    representations no policy trains on (d-mdp, jsae, jsae-c), so a long run's policy claims
    are not held back by the five-method comparison."""
    run = _scale_run("decisive", tmp_path)
    tasks = build_tasks(run, Execution())
    position = {task.name: i for i, task in enumerate(tasks)}
    assert len(position) == len(tasks)
    for task in tasks:
        assert all(position[dep] < position[task.name] for dep in task.deps), task.name
    last_policy = max(i for i, t in enumerate(tasks) if t.kind == "fit-policy")
    comparison = [t for t in tasks if t.kind == "fit-repr" and t.target[1] in ("d-mdp", "jsae")]
    assert comparison and all(position[t.name] > last_policy for t in comparison)
    read = [t for t in tasks if t.kind == "fit-repr" and t.target[1] == "sarl"]
    assert all(position[t.name] < last_policy for t in read)


def test_local_jobs_run_chains_at_once_and_a_budget_starts_only_what_fits(tmp_path, monkeypatch):
    """The chain scheduler without the commands: with 2 jobs two chains overlap and each is
    recorded as it finishes; a chain whose estimate does not fit the time left never starts."""
    import threading
    import time

    from sarl_cli.experiments import runner
    from sarl_cli.experiments.chains import Chain
    from sarl_cli.experiments.estimates import Estimate
    from sarl_cli.experiments.records import RecordStore

    lock, running, peak = threading.Lock(), [0], [0]

    def fake_chain(chain, plan, quiet, mode):
        with lock:
            running[0] += 1
            peak[0] = max(peak[0], running[0])
        time.sleep(0.3)
        with lock:
            running[0] -= 1
        record = {"chain": chain.name, "request": {"dataset": {"samples": 1}}}
        return {**record, "dataset": {"fingerprint": "sha256:0"}}, {}, 0.005

    monkeypatch.setattr(runner, "run_chain", fake_chain)
    chains = [Chain(name, "maze6", "sarl", 0, ()) for name in ("a", "b", "c")]
    estimates = {"a": Estimate(1, "model"), "b": Estimate(1, "model"), "c": Estimate(90, "model")}
    store = RecordStore(tmp_path / "records")
    deadline = time.time() + 30 * 60  # 30 minutes: c's 90 never fits
    plan = runner.ChainRun(None, None, store, estimates, deadline)
    assert sorted(runner.run_chains_local(chains, plan, jobs=2)) == ["a", "b"]
    assert peak[0] == 2 and store.names() == ["a", "b"]


def test_on_record_runs_after_each_chain_is_written_and_its_failure_is_a_warning(
    tmp_path, monkeypatch, capsys
):
    """`--on-record` sees each chain's name and the records folder once its record is on
    disk (what a job needs to commit it); a failing command warns, and the job goes on."""
    from sarl_cli.experiments import runner
    from sarl_cli.experiments.chains import Chain
    from sarl_cli.experiments.estimates import Estimate
    from sarl_cli.experiments.records import RecordStore

    def fake_chain(chain, plan, quiet, mode):
        record = {"chain": chain.name, "request": {"dataset": {"samples": 1}}}
        return {**record, "dataset": {"fingerprint": "sha256:0"}}, {}, 0.005

    monkeypatch.setattr(runner, "run_chain", fake_chain)
    chains = [Chain(name, "maze6", "sarl", 0, ()) for name in ("a", "b")]
    store, seen = RecordStore(tmp_path / "records"), tmp_path / "seen.txt"
    # the hook lists the records folder, so it fails unless its chain's file is there
    record = '"$SARL_RECORDS/chains/$SARL_CHAIN.json.gz"'
    hook = f'ls {record} >/dev/null && echo "$SARL_CHAIN" >> {seen}'
    estimates = {c.name: Estimate(1, "model") for c in chains}
    plan = runner.ChainRun(None, None, store, estimates, on_record=hook)
    assert runner.run_chains_local(chains, plan, jobs=1) == ["a", "b"]
    assert seen.read_text().split() == ["a", "b"]
    assert "warning" not in capsys.readouterr().out

    other = RecordStore(tmp_path / "other")
    failing = runner.ChainRun(None, None, other, dict(estimates), on_record="exit 3")
    assert runner.run_chains_local(chains, failing, jobs=1) == ["a", "b"]
    out = capsys.readouterr().out
    assert out.count("warning: --on-record exited with 3 after") == 2
    assert other.names() == ["a", "b"]


def test_on_record_reaches_the_chain_scheduler(tmp_path, monkeypatch):
    from sarl_cli.experiments import driver

    seen = []
    monkeypatch.setattr(
        driver, "run_chains_local", lambda order, plan, jobs: seen.append(plan.on_record) or []
    )
    args = ["reproduce", "--scale", str(tiny_scale(tmp_path)), "--work", str(tmp_path / "w")]
    result = CliRunner().invoke(app, [*args, "--on-record", "git status", "--device", "cpu"])
    assert result.exit_code == 0, result.output
    assert seen == ["git status"]


def test_a_blank_on_record_is_one_line(tmp_path):
    result = CliRunner().invoke(app, ["reproduce", "--scale", "smoke", "--on-record", " "])
    assert result.exit_code == 2
    assert (
        result.output.strip() == "error: --on-record: give a shell command, or leave the option out"
    )


def test_an_older_artifact_lists_only_the_changes_its_stage_runs(monkeypatch):
    """Without a module record, the files changed since its commit are narrowed to the modules
    a like artifact's stage ran (the reader judges; it is never called equivalent so)."""
    import sarl_cli.provenance as provenance

    changed = ["cli.py", "experiments/x.py"]
    monkeypatch.setattr(provenance, "changed_since", lambda commit: changed)
    monkeypatch.setattr(census, "changed_since", lambda commit: changed)
    old = {"sources_sha256": "sha256:ef", "git_commit": "a" * 40, "git_dirty": False}
    assert census.standing(old, None) == (
        "other", "changed since its commit: cli.py, experiments/x.py"
    )  # fmt: skip
    kind, why = census.standing(old, {"cli.py", "repr/stage.py"})
    assert kind == "other"
    assert (
        why == "changed since its commit among the 2 modules its stage's artifacts here ran: cli.py"
    )
    assert census.standing(old, {"repr/stage.py"})[1].endswith("ran: none")
    seed = Path("w/runs/repr/maze14-sarl-s2.pt")
    assert census.like_key(_scale_run("smoke", Path("w")), seed) == "runs/repr"


def test_a_report_links_only_the_figures_whose_inputs_are_finished(tmp_path):
    """A report rendered mid-run says which figures wait for their inputs, and never links an
    image that happens to lie in the figures folder (a stale one of an earlier run)."""
    run = _scale_run("smoke", tmp_path)
    run.figures.mkdir(parents=True)
    (run.figures / "curves-maze14.png").write_bytes(b"png")
    text = _report(run)
    assert text.startswith("# Reproduction results") and "![" not in text
    assert "*`curves-maze14.png` is drawn when its inputs have finished.*" in text
    assert "*`pca-maze6.png` is drawn when its inputs have finished.*" in text


def test_a_change_only_to_how_the_code_is_recorded_keeps_an_artifact_equivalent():
    from sarl_cli.provenance import code_version, module_digests

    ran = {**module_digests(), "provenance.py": "0" * 16}
    recorded = {**code_version(), "sources_sha256": "sha256:01", "modules": ran}
    kind, why = census.standing(recorded, None)
    assert kind == "equivalent" and why.startswith("only provenance.py differs")
    recorded["modules"] = {**ran, "cli.py": "1" * 16}
    assert census.standing(recorded, None) == (
        "other", "changed among the modules it ran: cli.py, provenance.py"
    )  # fmt: skip


@pytest.mark.usefixtures("fabricated_representations")
def test_the_dmc_published_table_sets_the_scales_groups_beside_it_in_its_statistic(tmp_path):
    """Beside CURL's and DrQ's mean ± std at 100k env steps, each of the scale's groups in the
    same statistic (the final evaluation's return over seeds, sample std), and what the scale
    spends beside the policies' budget: the representation's random env steps."""
    run = _scale_run("dmc", tmp_path)
    latent = run.policy_groups("cartpole_swingup")[0]
    assert (latent.algo, latent.method) == ("td3", "sarl")

    def episodes(seed):
        return [{"episode": 0, "env_step": 100_000, "length": 125, "return": 0.0, "success": None}]

    def evals(seed):  # 500, 510, ..., 590 over the 10 seeds: 545 ± 30 (ddof 1)
        return [{"env_step": 100_000, "mean_return": 500.0 + 10 * seed, "mean_length": 125.0}]

    _fake_group(run, latent, "dm_control/cartpole-swingup-v0", episodes, evals)
    cartpole = _report(run).split("`cartpole_swingup`: ")[1].split("`reacher_easy`: ")[0]
    assert (
        "| sarl: latent TD3 on sarl | 545 ± 30 | `cartpole_swingup-td3-sarl`, 10 seeds, at "
        "100000 env steps |"
    ) in cartpole
    assert "| sarl: latent SAC on sarl | not finished yet | `cartpole_swingup-sac-sarl` |" in (
        cartpole
    )
    assert "on 20000 random transitions (160000 env steps at action repeat 8)" in cartpole
    assert "one fit serves all 10 policy seeds, so the ± spans the policy seeds alone" in cartpole
