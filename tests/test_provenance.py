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
    code_version,
    describe_code,
    git_state,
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


def test_every_artifact_records_its_code(maze6_store, tiny_maze_store, tmp_path):
    _, attrs = maze6_store
    assert attrs["code"] == code_version()
    config = ReprConfig(method="oracle")
    out = tmp_path / "o.pt"
    run = fit_representation(tiny_maze_store, config, torch.device("cpu"), out, False)
    assert run.metadata["code"] == code_version()
    assert json.loads((tmp_path / "o.pt.json").read_text())["code"] == code_version()
    policy = save_checkpoint(tmp_path / "p.pt", "policy", {}, {"algo": "dqn"}, False)
    assert policy["code"] == code_version()  # fit-policy's seed checkpoints go through here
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
