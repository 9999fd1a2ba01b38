"""Code provenance: every artifact names the code that made it, and `sarl info` shows it."""

from __future__ import annotations

import json
import shutil

import torch
from typer.testing import CliRunner

from sarl_cli.checkpoint import save_checkpoint
from sarl_cli.cli import app
from sarl_cli.methods import ReprConfig
from sarl_cli.provenance import (
    PACKAGE_DIR,
    changed_modules,
    changed_since,
    code_version,
    describe_code,
    equivalence,
    git_state,
    module_digests,
    same_code,
    sources_sha256,
)
from sarl_cli.repr.stage import fit_representation


def test_the_code_is_named_by_its_sources_and_from_a_checkout_by_its_commit():
    code = code_version()
    assert code is code_version()  # once per process
    assert code["sources_sha256"].startswith("sha256:") and code["sarl_version"]
    if (PACKAGE_DIR.parent / ".git").exists():  # a checkout (CI's clone, an editable install)
        assert len(code["git_commit"]) == 40 and isinstance(code["git_dirty"], bool)
    else:  # an exported tree or an installed copy: the sources' hash alone names the code
        assert "git_commit" not in code
    assert same_code(dict(code)) and not same_code(None)
    assert not same_code({**code, "sources_sha256": "sha256:other"})
    shown = describe_code(code)
    dirty = " (dirty)" if code.get("git_dirty") else ""
    git = f", git {code['git_commit'][:12]}{dirty}" if "git_commit" in code else ""
    assert shown.startswith(f"sarl {code['sarl_version']}{git}, sources ")
    assert describe_code(None).startswith("not recorded")


def test_an_installed_copy_has_no_git_state_and_the_same_hash_until_edited(tmp_path):
    copy = tmp_path / "site-packages" / "sarl_cli"
    shutil.copytree(PACKAGE_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert git_state(copy) is None
    assert sources_sha256(copy) == sources_sha256(PACKAGE_DIR)
    (copy / "errors.py").write_text((copy / "errors.py").read_text() + "\n# edited\n")
    assert sources_sha256(copy) != sources_sha256(PACKAGE_DIR)


def _recorded(code: dict, *modules: str) -> None:
    """``code`` is the running code's record, with the modules it names among those it ran."""
    assert {k: v for k, v in code.items() if k != "modules"} == code_version()
    ran = code["modules"]
    assert all(ran[m] == module_digests()[m] for m in modules), (modules, sorted(ran))


def test_every_artifact_records_its_code(maze6_store, tiny_maze_store, tmp_path):
    _, attrs = maze6_store
    _recorded(attrs["code"], "data/collect.py", "provenance.py")
    config = ReprConfig(method="oracle")
    out = tmp_path / "o.pt"
    run = fit_representation(tiny_maze_store, config, torch.device("cpu"), out, False)
    _recorded(run.metadata["code"], "repr/stage.py", "checkpoint.py")
    _recorded(json.loads((tmp_path / "o.pt.json").read_text())["code"], "repr/stage.py")
    policy = save_checkpoint(tmp_path / "p.pt", "policy", {}, {"algo": "dqn"}, False)
    _recorded(policy["code"], "checkpoint.py")  # fit-policy's seed checkpoints go through here
    figure = CliRunner().invoke(app, ["plot", "pca", str(out), "--out", str(tmp_path / "f")])
    assert figure.exit_code == 0, figure.output
    (note,) = (tmp_path / "f").glob("*.json")
    assert json.loads(note.read_text())["code"] == code_version()


def test_info_shows_the_code_of_a_checkpoint_and_of_a_dataset(
    maze6_store, tiny_maze_store, tmp_path
):
    out = tmp_path / "o.pt"
    fit_representation(
        tiny_maze_store, ReprConfig(method="oracle"), torch.device("cpu"), out, False
    )
    runner = CliRunner()
    for path in (out, maze6_store[0]):
        result = runner.invoke(app, ["info", str(path)], env={"COLUMNS": "200"})
        assert result.exit_code == 0, result.output
        assert f"{describe_code(code_version())} (this sarl's code)" in result.output
    sidecar = json.loads((tmp_path / "o.pt.json").read_text())
    assert "fingerprint" in runner.invoke(app, ["info", str(out)]).output
    older = {key: value for key, value in sidecar.items() if key != "code"}
    save_checkpoint(tmp_path / "old.pt", "representation", {}, older, False)
    # a checkpoint written without a code record (as before this existed)
    payload = torch.load(tmp_path / "old.pt", weights_only=True)
    del payload["metadata"]["code"]
    torch.save(payload, tmp_path / "old.pt")
    result = runner.invoke(app, ["info", str(tmp_path / "old.pt")], env={"COLUMNS": "200"})
    assert "not recorded" in result.output and "not this sarl's code" in result.output


def test_an_artifact_whose_modules_are_unchanged_ran_equivalent_code(tmp_path):
    """Another commit's artifact is equivalent where every module it ran is byte-identical
    here; otherwise the modules that differ are named."""
    ran = {**code_version(), "sources_sha256": "sha256:" + "ab" * 32, "modules": module_digests()}
    kind, why = equivalence(ran)
    assert kind == "equivalent" and f"the {len(ran['modules'])} modules it ran" in why
    edited = {**ran, "modules": {**ran["modules"], "provenance.py": "0" * 16, "gone.py": "1"}}
    assert changed_modules(edited) == ["gone.py", "provenance.py"]
    assert equivalence(edited) == (
        "other", "changed among the modules it ran: gone.py, provenance.py"
    )  # fmt: skip
    assert equivalence(dict(code_version()))[0] == "same"
    assert equivalence(None) == ("other", "its code is not recorded")
    dirty = {"sources_sha256": "sha256:cd", "git_commit": "f" * 40, "git_dirty": True}
    assert "uncommitted changes" in equivalence(dirty)[1]


def test_an_artifact_without_modules_is_compared_by_its_commit(tmp_path):
    import subprocess

    package = tmp_path / "repo" / "pkg"
    package.mkdir(parents=True)
    (package / "a.py").write_text("A = 1\n")
    (package / "notes.txt").write_text("not code\n")

    def git(*args):
        return subprocess.run(
            ["git", "-C", str(package.parent), *args], capture_output=True, text=True, check=True
        ).stdout.strip()

    git("init", "-q")
    git("add", "-A")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "one")
    commit = git("rev-parse", "HEAD")
    assert changed_since(commit, package) == []
    (package / "a.py").write_text("A = 2\n")
    (package / "notes.txt").write_text("edited\n")
    assert changed_since(commit, package) == ["a.py"]
    assert changed_since("0" * 40, package) is None


def test_an_artifact_names_the_code_its_process_started_with(tmp_path, monkeypatch):
    """A checkout that changes under a long run (an edit, a commit) does not change what the
    run's artifacts record: each module's file and the sources as the process found them."""
    import hashlib
    import importlib

    from sarl_cli import provenance

    package = tmp_path / "startpkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "stage.py").write_text("x = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.import_module("startpkg.stage")
    monkeypatch.setattr(provenance, "PACKAGE_DIR", package)
    provenance.started_with.cache_clear()
    provenance.code_version.cache_clear()
    try:
        provenance.started_with()  # as a command starts
        sources = provenance.sources_sha256(package)
        (package / "stage.py").write_text("x = 2\n")  # the checkout changes under the run
        recorded = provenance.code_record()
        first = hashlib.sha256(b"x = 1\n").hexdigest()[:16]
        assert provenance.module_digests(package)["stage.py"] == first
        assert recorded["sources_sha256"] == sources != provenance.sources_sha256(package)
    finally:
        provenance.started_with.cache_clear()
        provenance.code_version.cache_clear()


def test_a_command_imports_only_its_own_command_module(tmp_path):
    """`sarl collect` in a process of its own (as the reproduction runs every task): its
    dataset's code census names collect's command and none of the others, so editing
    another command's options or help leaves the dataset's code equivalent."""
    import subprocess
    import sys

    from sarl_cli.data import read_metadata

    out = tmp_path / "d.zarr"
    args = ["collect", "--env", "sarl/Maze-v0", "--env-kwarg", "size=3", "--samples", "50"]
    command = [sys.executable, "-m", "sarl_cli", *args, "--out", str(out)]
    subprocess.run(command, check=True, capture_output=True, timeout=300)
    ran = read_metadata(out)["code"]["modules"]
    assert {"cli.py", "commands/common.py", "commands/collect.py"} <= set(ran)
    others = [m for m in ran if m.startswith(("commands/", "experiments/", "plotting/"))]
    assert sorted(others) == ["commands/__init__.py", "commands/collect.py", "commands/common.py"]
