"""Published scores at 100k env steps on DMC tasks from pixels, the reference points a `dmc`
scale's report cites beside its own returns.

Checked against a full-text transcription of CURL's paper (its Table 1, the version whose
first author is Laskin: cartpole swingup 582 ± 146; an earlier version gives 597 ± 170) and,
for DrQ, against the 100k scores later papers quote from it (TD-MPC's Table 1 among them), not
against DrQ's PDF itself. Means ± standard deviation over seeds, episode return (higher is
better, at most 1000).
"""

from __future__ import annotations

from dataclasses import dataclass

CURL = "Laskin et al. 2020 (CURL), Table 1"
DRQ = "Kostrikov et al. 2020 (DrQ), as later papers quote it"
#: Why none of these is sarl's like for like.
NOT_LIKE_FOR_LIKE = (
    "CURL, DrQ and pixel SAC train their encoder with the RL loss on the agent's own "
    "experience; sarl's encoder is frozen, learned beforehand from random interaction, and its "
    "dataset's env steps are not counted in the policy's budget. State SAC sees the physical "
    "state, like sarl's oracle, but is SAC, not TD3."
)


@dataclass(frozen=True)
class Score:
    method: str
    mean: float
    std: float
    source: str


PUBLISHED_100K: dict[str, tuple[Score, ...]] = {
    "dm_control/cartpole-swingup-v0": (
        Score("CURL", 582, 146, CURL),
        Score("DrQ", 759, 92, DRQ),
        Score("SAC from pixels", 419, 40, CURL),
        Score("SAC from the state", 835, 22, CURL),
    ),
    "dm_control/reacher-easy-v0": (
        Score("CURL", 538, 233, CURL),
        Score("DrQ", 601, 213, DRQ),
        Score("SAC from pixels", 145, 30, CURL),
        Score("SAC from the state", 746, 25, CURL),
    ),
}


def published_rows(env_id: str) -> list[str]:
    """The markdown rows of ``env_id``'s published 100k scores (none for another env)."""
    return [
        f"| {s.method} | {s.mean:.0f} ± {s.std:.0f} | {s.source} |"
        for s in PUBLISHED_100K.get(env_id, ())
    ]
