#!/usr/bin/env bash
# Commit a scale's records together with its committed report and figures rendered again from
# them, and the README's generated blocks, in one commit: a records-only commit leaves the
# committed report behind its records, which the re-render test then fails on.
#
# As the hook of a job spread over sessions (run from the repository root):
#     sarl reproduce --scale robot --budget 120 --records examples/records/robot \
#         --on-record 'examples/commit_chain.sh robot'
# or by hand after a chain was recorded: examples/commit_chain.sh robot
#
# It renders with the code of this checkout (not that of a job started from an older
# worktree, which may put itself first on PYTHONPATH). Where the render fails, the records
# are committed alone, so no finished chain is lost; render and commit again by hand.
set -euo pipefail
scale="${1:?usage: examples/commit_chain.sh SCALE}"
cd "$(dirname "$0")/.."
# One at a time: jobs of two scales running side by side would race for git's index.
exec 9>"$(git rev-parse --git-dir)/commit_chain.lock"
flock 9
report="examples/RESULTS-$scale.md"
records="examples/records/$scale"
cpu="$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), family $(grep -m1 'cpu family' /proc/cpuinfo | cut -d: -f2 | xargs)"
what="Records: $scale chain ${SARL_CHAIN:-(by hand)} ($cpu)"
# One && chain: `set -e` does not act inside an `if` condition, so a failed render on a line of
# its own would be passed over and the records committed under "rendered again".
render() {
  env PYTHONPATH="$PWD" python -m sarl_cli reproduce --scale "$scale" --report-only \
    --report "$report" >/dev/null &&
    env PYTHONPATH="$PWD" python examples/sync_readme.py >/dev/null
}
if render; then
  synced=$(env PYTHONPATH="$PWD" python -c \
    'from sarl_cli.experiments.summary import CLAIMS_REPORT, SYNCED; print(*SYNCED, CLAIMS_REPORT)')
  # shellcheck disable=SC2086  # the synced paths are plain relative paths, one per word
  paths=()  # git refuses a pathspec that matches nothing: a scale with no figures yet has none
  for path in "$records" "$report" "examples/figures-$scale" $synced; do
    if [ -e "$path" ] || git ls-files --error-unmatch -- "$path" >/dev/null 2>&1; then
      paths+=("$path")
    fi
  done
  git add -A -- "${paths[@]}"
  git diff --cached --quiet -- "${paths[@]}" ||  # nothing new: an earlier call committed it
    git commit -q -m "$what, with its report rendered again" -- "${paths[@]}"
else
  echo "commit_chain.sh: the report did not render; committing the records alone" >&2
  git add -A -- "$records"
  git diff --cached --quiet -- "$records" ||
    git commit -q -m "$what (its report not rendered again)" -- "$records"
fi
