"""The CLI runner and the one-line-error check that CLI tests share."""

from __future__ import annotations

from typer.testing import CliRunner

from sarl_cli.cli import app

runner = CliRunner()


def invoke(*args) -> object:
    """``sarl ARGS...`` in this process (arguments converted to text)."""
    return runner.invoke(app, [str(a) for a in args])


def assert_one_line_error(result, fragment: str) -> None:
    """A non-zero exit with no traceback and one line of output that contains ``fragment``."""
    assert result.exit_code != 0, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and fragment in lines[0], result.output
