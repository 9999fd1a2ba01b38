#!/usr/bin/env bash
# "Any policy gradient algorithm" (the paper's Discussion), put to the test on maze14 at the
# decisive scale's sizes: SB3's PPO and SAC in sarl's latent action space, beside the paper's
# TD3 (latent actions) and DQN (env actions, on mdp-h), PPO in the env's own actions on the
# same states (the control for the action space), and each on the true state (the oracle) as
# its calibration. Needs the sb3 extra. Every command is a plain sarl command;
# rerun with --resume to keep what has finished. Then:
#   python examples/any_policy_gradient_report.py WORK > examples/RESULTS-any-policy-gradient.md
set -euo pipefail
WORK=${1:-runs-any-policy-gradient}
mkdir -p "$WORK" && cd "$WORK"

SEEDS=10 STEPS=6000 EVAL_EVERY=1500 WORKERS=${WORKERS:-2}
# The representations as the decisive scale trains them: 8000 transitions, 40 epochs.
[ -e datasets/maze14.zarr ] || sarl collect --env maze14 --samples 8000 --out datasets/maze14.zarr
for method in sarl mdp-h oracle; do
  [ -e "runs/repr/maze14-$method-s0.pt" ] || sarl fit-repr --data datasets/maze14.zarr \
    --method "$method" --epochs 40 --patience 0 --min-rel-delta 0 --seed 0 \
    --precision auto --out "runs/repr/maze14-$method-s0.pt"
done

policy() {  # ALGO METHOD NAME [--set k=v ...]
  local algo=$1 method=$2 name=$3
  shift 3
  sarl fit-policy --algo "$algo" --repr "runs/repr/maze14-$method-s0.pt" --seeds "$SEEDS" \
    --steps "$STEPS" --eval-every "$EVAL_EVERY" --set eval_episodes=3 --workers "$WORKERS" \
    --out "runs/policy/$name" --resume --quiet "$@"
}
# SB3's defaults but for PPO's rollout length: 2048 steps a rollout would leave 2 updates in
# a 6000-step budget, so PPO collects 256 (23 updates of 10 epochs).
PPO=(--set n_steps=256 --set batch_size=64)
for method in sarl oracle; do
  policy td3 "$method" "maze14-td3-$method"
  policy sb3:PPO "$method" "maze14-sb3-ppo-$method" "${PPO[@]}"
  policy sb3:SAC "$method" "maze14-sb3-sac-$method"
  # the control: PPO on the same states, in the env's 8 actions instead of the latent box
  policy sb3:PPO "$method" "maze14-sb3-ppo-env-$method" "${PPO[@]}" --set sb3_actions=env
done
for method in mdp-h oracle; do
  policy dqn "$method" "maze14-dqn-$method"
done
