"""Whether an env's actions can be told apart from one transition, and whether a
representation's action decoder does: what bounds robot8's held-out action accuracy.

    python examples/action_identifiability.py runs/repr/robot8-sarl-s0.pt datasets/robot8.zarr

Prints, on the representation's own held-out split (by episode):

- per action, its ground-truth motion over one control period (mean forward displacement in
  the robot's frame, and mean heading change; mazes: row and column change), and the share of
  its transitions that end the episode (a crash or arrival cuts the motion short);
- the decoder's confusion matrix, argmax δ_d(ψ_e(φ_e(o), a)) against a, and its accuracy per
  action.

Two actions whose motions coincide would be one action to any representation; an accuracy near
1/K with distinct motions means the decoder has not learned yet (budget), not that the env
hides its actions.
"""

from __future__ import annotations

import argparse

import numpy as np

from sarl_cli import load_representation
from sarl_cli.data import load_dataset
from sarl_cli.envs.registry import action_names, is_grid_maze
from sarl_cli.repr.batching import split_by_episode


def motion(dataset, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, str]:
    """Per row, the ground truth's displacement (forward, and heading change for the robot;
    row and column change for a maze) and the two columns' names."""
    state, after = dataset["state"][rows], dataset["next_state"][rows]
    if is_grid_maze(dataset.meta["env_id"]):
        return after[:, 0] - state[:, 0], after[:, 1] - state[:, 1], "d row, d col"
    heading = state[:, 2]
    dx, dy = after[:, 0] - state[:, 0], after[:, 1] - state[:, 1]
    forward = dx * np.cos(heading) + dy * np.sin(heading)
    turn = np.angle(np.exp(1j * (after[:, 2] - heading)))  # wrapped to (-pi, pi]
    return forward, np.degrees(turn), "forward m, turn deg"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("representation")
    parser.add_argument("dataset")
    args = parser.parse_args()
    rep = load_representation(args.representation)
    dataset = load_dataset(args.dataset)
    config = rep.metadata["config"]
    _, test = split_by_episode(dataset["episode"], config["eval_fraction"], config["seed"])
    actions = dataset["action"][test]
    k = int(dataset.meta["n_actions"])
    names = action_names(dataset.meta["env_id"], k)
    first, second, columns = motion(dataset, test)
    ended = dataset["terminated"][test]
    print(
        f"{len(test)} held-out transitions of {dataset.meta['env_id']}; motion columns: {columns}"
    )
    print(
        f"{'action':>16} {'n':>5} {'mean 1':>8} {'sd 1':>7} {'mean 2':>8} {'sd 2':>7} {'ends':>6}"
    )
    for a in range(k):
        rows = actions == a
        print(
            f"{names[a]:>16} {rows.sum():5d} {first[rows].mean():8.3f} {first[rows].std():7.3f} "
            f"{second[rows].mean():8.2f} {second[rows].std():7.2f} {ended[rows].mean():6.2f}"
        )
    if not rep.has_action_encoder:
        return
    latents = rep.encode(dataset["obs"][test], dataset["state"][test])
    decoded = rep.decode_actions(rep.encode_actions(latents, actions))
    confusion = np.zeros((k, k), dtype=np.int64)
    np.add.at(confusion, (actions, decoded), 1)
    print(
        f"\ndecoder confusion (rows: true action, columns: decoded); accuracy "
        f"{(decoded == actions).mean():.3f}"
    )
    print(" " * 16 + "".join(f"{n[:7]:>8}" for n in names) + "  accuracy")
    for a in range(k):
        share = confusion[a, a] / max(1, confusion[a].sum())
        print(f"{names[a]:>16}" + "".join(f"{c:8d}" for c in confusion[a]) + f"  {share:8.3f}")


if __name__ == "__main__":
    main()
