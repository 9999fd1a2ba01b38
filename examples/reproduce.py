"""``sarl reproduce``, writing a scale's report beside this script as the committed reports are,
``examples/RESULTS-<scale>.md`` (then ``python examples/sync_readme.py`` rewrites
``examples/RESULTS.md``, the five claims, from them).

    python examples/reproduce.py --scale decisive     # = sarl reproduce --scale decisive
                                                      #   --report examples/RESULTS-decisive.md
    python examples/reproduce.py --scale robot --report-only

Every other option is ``sarl reproduce``'s (``sarl reproduce --help``).
"""

from __future__ import annotations

import sys
from pathlib import Path

from sarl_cli.cli import main


def committed_report(scale: str) -> Path:
    """``RESULTS-<scale>.md`` beside this script (a scale file's stem for a file)."""
    return Path(__file__).parent / f"RESULTS-{Path(scale).stem}.md"


if __name__ == "__main__":
    args = sys.argv[1:]
    scale = next((a.split("=", 1)[1] for a in args if a.startswith("--scale=")), None)
    if "--scale" in args:
        scale = args[args.index("--scale") + 1]
    if not any(a == "--report" or a.startswith("--report=") for a in args):
        args += ["--report", str(committed_report(scale or "quick"))]
    sys.argv = ["sarl", "reproduce", *args]
    main()
