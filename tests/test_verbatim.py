"""What a user typed is what they read back (issue #28): paths, env ids, wrapper specs, settings
and error texts print verbatim, never read as rich markup (``[red]``, ``[/]``) or emoji codes
(``:x:``); and ``--wrapper`` names a ``gymnasium.Wrapper`` subclass or is refused uncalled."""

from __future__ import annotations

import io
import re

import pytest
import sarl_test_envs
import torch
from typer.testing import CliRunner

from sarl_cli.cli import app
from sarl_cli.console import terminal_progress
from sarl_cli.envs.third_party import ObsSpec, make_env
from sarl_cli.errors import UsageError

runner = CliRunner()
#: A folder name with brackets, a closing tag, style tags and an emoji code; "[/]" makes it two
#: folders deep. ``rich`` would drop or choke on each, and turn ":x:" into EMOJI.
WEIRD = "exp[2] [/]x [bold]b :x: [red]"
EMOJI = "\N{CROSS MARK}"
MAZE = ["--env", "sarl/Maze-v0", "--env-kwarg", "size=3"]
POLICY = ["--algo", "dqn", "--steps", "40", "--eval-every", "20"]
POLICY += ["--set", "start_steps=10", "--set", "eval_episodes=1", "--set", "batch_size=8"]


def invoke(args: list[str]):
    return runner.invoke(app, args)


def assert_clean(result, exit_code: int, fragments: list[str]) -> None:
    """The exit code, no traceback, no emoji or escape codes, and each fragment on one line."""
    assert result.exit_code == exit_code, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output and EMOJI not in result.output
    assert "\x1b" not in result.output
    for fragment in fragments:
        assert fragment in result.output, (fragment, result.output)


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    """A workspace inside WEIRD: d.zarr, r.pt (mdp-h), a policy run "runs [bold]:x:" with a
    seed killed before its first checkpoint, and a file in the way of one output."""
    root = tmp_path_factory.mktemp("verbatim") / WEIRD
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for args in (
            ["collect", *MAZE, "--samples", "200", "--n-envs", "4", "--out", f"{root}/d.zarr"],
            ["fit-repr", "--method", "mdp-h", "--data", f"{root}/d.zarr", "--epochs", "1"]
            + ["--out", f"{root}/r.pt"],
            ["fit-policy", *POLICY, "--repr", f"{root}/r.pt", "--out", f"{root}/runs [bold]:x:"],
        ):
            result = invoke(args)
            assert result.exit_code == 0, (args, result.output)
    finally:
        torch.set_num_threads(threads)
    (root / "runs [bold]:x:" / "seed-1").mkdir()
    (root / "file [bold] :x:").write_text("in the way")
    return root


#: (command line with {ws}, exit code, fragments the output holds verbatim, with {ws})
CASES = {
    "collect": (
        ["collect", *MAZE, "--samples", "10", "--out", "{ws}/new [/].zarr"],
        0,
        ["to {ws}/new [/].zarr\n"],
    ),
    "info": (["info", "{ws}/d.zarr"], 0, ["{ws}/d.zarr\n"]),
    "fit-repr": (
        ["fit-repr", "--method", "mdp-h", "--data", "{ws}/d.zarr", "--epochs", "1"]
        + ["--out", "{ws}/new :x:.pt"],
        0,
        ["wrote {ws}/new :x:.pt\n"],
    ),
    "fit-policy": (
        ["fit-policy", *POLICY, "--repr", "{ws}/r.pt", "--out", "{ws}/pol [bold]new[/]"],
        0,
        ["wrote {ws}/pol [bold]new[/]\n"],
    ),
    "plot-pca": (
        ["plot", "pca", "{ws}/r.pt", "--out", "{ws}/figs [/]", "--max-points", "50"],
        0,
        ["wrote {ws}/figs [/]/r-pca.png, {ws}/figs [/]/r-pca.pdf"],
    ),
    "plot-compare": (
        ["plot", "compare", "{ws}/r.pt", "{ws}/r.pt", "--out", "{ws}/figs [/]"]
        + ["--max-points", "50", "--name", "cmp [red]:x:"],
        0,
        ["wrote {ws}/figs [/]/cmp [red]:x:.png"],
    ),
    "plot-curves": (
        ["plot", "curves", "{ws}/runs [bold]:x:", "--out", "{ws}/figs [/]"],
        0,
        ["note: runs [bold]:x:/seed-1 left out: ", "wrote {ws}/figs [/]/curves-Maze-v0.png"],
    ),
    "collect-exists": (
        ["collect", *MAZE, "--samples", "10", "--out", "{ws}/d.zarr"],
        1,
        ["{ws}/d.zarr"],
    ),
    "collect-blocked": (
        ["collect", *MAZE, "--samples", "10", "--out", "{ws}/file [bold] :x:/d.zarr"],
        1,
        ["{ws}/file [bold] :x:"],
    ),
    "collect-module-env": (["collect", "--env", "maze6:x:"], 2, ["--env maze6:x:"]),
    "collect-unknown-env": (
        ["collect", "--env", "[bold]Nope[/]-v0"],
        2,
        ["unknown env '[bold]Nope[/]-v0'"],
    ),
    "collect-env-kwarg": (["collect", "--env-kwarg", "goal=[/]"], 2, ["got '[/]'"]),
    "collect-wrapper": (
        ["collect", "--wrapper", "no[/]such.module:X:x:"],
        2,
        ["cannot import module 'no[/]such.module' of --wrapper no[/]such.module:X:x:"],
    ),
    "info-missing": (["info", "{ws}/[red]x:x:.zarr"], 1, ["no dataset at {ws}/[red]x:x:.zarr"]),
    "fit-repr-missing": (
        ["fit-repr", "--data", "{ws}/none [/].zarr"],
        1,
        ["{ws}/none [/].zarr"],
    ),
    "fit-repr-method": (["fit-repr", "--method", "[red]m:x:"], 2, ["'[red]m:x:'"]),
    "fit-repr-setting": (["fit-repr", "--set", "hinge=[bold]:x:"], 2, ["got '[bold]:x:'"]),
    "fit-policy-missing": (
        ["fit-policy", "--repr", "{ws}/none [/].pt"],
        2,
        ["no representation checkpoint at {ws}/none [/].pt"],
    ),
    "fit-policy-setting": (["fit-policy", "--set", "algo=[/]:x:"], 2, ["'[/]:x:'"]),
    "plot-pca-missing": (["plot", "pca", "{ws}/none :x:.pt"], 1, ["{ws}/none :x:.pt"]),
    "plot-compare-kind": (
        ["plot", "compare", "{ws}/r.pt", "--kind", "[bold]:x:"],
        2,
        ["got '[bold]:x:'"],
    ),
    "plot-curves-missing": (["plot", "curves", "{ws}/none [/]"], 1, ["{ws}/none [/]"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_every_command_prints_user_text_verbatim(case, ws):
    args, exit_code, fragments = CASES[case]
    result = invoke([a.replace("{ws}", str(ws)) for a in args])
    assert_clean(result, exit_code, [f.replace("{ws}", str(ws)) for f in fragments])
    if exit_code:  # a failure is one line
        assert len([line for line in result.output.splitlines() if line.strip()]) == 1, (
            result.output
        )


NOT_WRAPPERS = [
    ("builtins:print", "--wrapper builtins:print is a builtin function, not a gymnasium"),
    ("sarl_cli.errors:SarlError", "SarlError is a class derived from Exception, not a gymnasium"),
    ("os:system", "--wrapper os:system is a builtin function, not a gymnasium.Wrapper subclass"),
    ("nosuch.module:X", "cannot import module 'nosuch.module' of --wrapper nosuch.module:X"),
    ("sarl_test_envs:records_calls", "records_calls is a function, not a gymnasium.Wrapper"),
    ("gymnasium:Env", "--wrapper gymnasium:Env is an env class (a gymnasium.Env), not a"),
]


@pytest.mark.parametrize(("wrapper", "fragment"), NOT_WRAPPERS)
def test_a_wrapper_that_is_not_one_is_refused_uncalled(wrapper, fragment, tmp_path):
    out = tmp_path / "d.zarr"
    result = invoke(["collect", *MAZE, "--samples", "10", "--out", str(out), "--wrapper", wrapper])
    assert_clean(result, 2, [fragment])
    assert len(result.output.strip().splitlines()) == 1, result.output
    assert sarl_test_envs.CALLS == [] and not out.exists()


def test_a_recorded_wrapper_that_is_not_one_is_refused_on_replay(ws, tmp_path):
    """fit-policy rebuilds the env with the wrappers its representation's dataset recorded."""
    for wrapper, fragment in NOT_WRAPPERS[:-1]:
        payload = torch.load(ws / "r.pt", weights_only=True)
        payload["metadata"]["env_obs"] = {"wrappers": [{"class": wrapper, "kwargs": {}}]}
        torch.save(payload, tmp_path / "bad.pt")
        result = invoke(["fit-policy", *POLICY, "--repr", str(tmp_path / "bad.pt")])
        assert_clean(result, 2, [fragment])
        assert len(result.output.strip().splitlines()) == 1, result.output
        assert not (tmp_path / "runs").exists()
        obs = ObsSpec.from_attrs({"wrappers": [{"class": wrapper, "kwargs": {}}]})
        with pytest.raises(UsageError, match=re.escape(fragment)):
            make_env("sarl/Maze-v0", {"size": 3}, obs)
    assert sarl_test_envs.CALLS == []


def test_progress_descriptions_and_logged_lines_are_plain_text():
    from rich.console import Console

    screen = io.StringIO()
    target = Console(file=screen, width=80, force_terminal=True, color_system=None)
    with terminal_progress(target) as progress:
        progress.start("collect [/]:x:[bold]", 2)  # cut to 24 columns, never read as markup
        progress.advance(2)
        progress.log("epoch 1/1 [red]x:x: [/]")
    shown = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", screen.getvalue())
    assert "collect [/]:x:[bold]" in shown and "epoch 1/1 [red]x:x: [/]" in shown
    assert EMOJI not in shown


def test_curve_legends_show_run_names_as_they_are(ws, tmp_path):
    """matplotlib reads $...$ as mathtext (failing on some) and drops labels starting with _."""
    import shutil

    from sarl_cli.plotting.curves import curves_figure, load_group

    run = tmp_path / "_abl $5$ $\\foo{$"
    shutil.copytree(ws / "runs [bold]:x:" / "seed-0", run / "seed-0")
    fig = curves_figure([load_group(run)])
    (legend,) = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    texts = legend.get_texts()
    assert texts[0].get_text() == "_abl $5$ $\\foo{$ (n=1)" and not texts[0].get_parse_math()
    fig.savefig(tmp_path / "f.png")  # renders, no mathtext error
    result = invoke(["plot", "curves", str(run), "--out", str(tmp_path / "figs")])
    assert_clean(result, 0, [f"wrote {tmp_path}/figs/"])
