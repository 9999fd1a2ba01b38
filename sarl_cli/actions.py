"""An env's actions as every stage sees them: K discrete actions, or a bounded box of floats.

The paper studies discrete actions (one-hot into ψ_e, cross-entropy for δ_d); its footnote gives
the continuous case (the raw action vector into ψ_e, mean squared error for δ_d). One
:class:`ActionSpace` carries which case a dataset, a representation and a policy are in, so no
stage re-derives it from ``n_actions``. Datasets record it as the ``action_space`` attribute
(:meth:`ActionSpace.to_attr`). Pure numpy: envs and datasets import it without torch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sarl_cli.errors import UsageError


@dataclass(frozen=True)
class ActionSpace:
    """K discrete actions ``0..K-1`` (``n`` = K), or a box ``[low, high]`` of ``len(low)``
    floats (``n`` = 0).

    Build one with :meth:`discrete`, :meth:`box` or :meth:`from_gym`; both bounds of a box are
    finite, float32 values, and ``low < high`` in every dimension.
    """

    n: int = 0
    low: tuple[float, ...] = ()
    high: tuple[float, ...] = ()

    @classmethod
    def discrete(cls, n: int) -> ActionSpace:
        if type(n) is not int or n < 2:
            raise UsageError(f"a discrete action space needs at least 2 actions, got {n!r}")
        return cls(n=n)

    @classmethod
    def box(cls, low, high) -> ActionSpace:
        """A box from its bounds; an unbounded, non-finite or empty box is one line.

        Bounds are rounded inward to float32, the dtype actions are stored and sent in, so that
        a float32 action drawn or clipped into the box still lies in it (a float64 bound such
        as 0.1 has no float32 equal, and rounding to nearest could step outside).
        """
        low_list = _float32_inward(low, np.inf)
        high_list = _float32_inward(high, -np.inf)
        if not low_list or len(low_list) != len(high_list):
            raise UsageError(f"a box action space needs bounds of one size, got {low} and {high}")
        if not all(math.isfinite(v) for v in low_list + high_list):
            raise UsageError(
                f"sarl samples actions uniformly in the box, so its bounds must be finite; got "
                f"low {low_list}, high {high_list}"
            )
        if not all(lo < hi for lo, hi in zip(low_list, high_list, strict=True)):
            raise UsageError(f"a box action space needs low < high, got {low_list}, {high_list}")
        return cls(n=0, low=tuple(low_list), high=tuple(high_list))

    @classmethod
    def from_gym(cls, space: Any, env_id: str) -> ActionSpace:
        """``Discrete(K)`` (starting at 0) or a flat ``Box``, else one line naming the space."""
        import gymnasium as gym

        if isinstance(space, gym.spaces.Discrete):
            if int(space.start) != 0:
                raise UsageError(f"sarl needs actions 0..n-1; {env_id} has {space}")
            return cls.discrete(int(space.n))
        if (
            isinstance(space, gym.spaces.Box)
            and len(space.shape) == 1
            and np.issubdtype(space.dtype, np.floating)
        ):
            try:
                return cls.box(space.low, space.high)
            except UsageError as exc:
                raise UsageError(f"{env_id}: {exc}") from None
        raise UsageError(
            f"sarl needs discrete actions or a flat Box of floats; {env_id} has action space "
            f"{space}"
        )

    @classmethod
    def from_attr(cls, attr: dict[str, Any] | None, n_actions: int | None = None) -> ActionSpace:
        """Read :meth:`to_attr` back; ``None`` (stores and checkpoints from before continuous
        actions) is the discrete space of ``n_actions``."""
        if attr is None:
            if n_actions is None:
                raise UsageError("no action space recorded, and no action count")
            return cls.discrete(int(n_actions))
        if attr.get("type") == "discrete":
            return cls.discrete(int(attr["n"]))
        if attr.get("type") == "box":
            return cls.box(attr["low"], attr["high"])
        raise UsageError(f"unknown action space {attr!r}")

    def to_gym(self) -> Any:
        """The gymnasium space: ``Discrete(K)`` or a float32 ``Box`` (what :meth:`from_gym`
        reads back as this space)."""
        import gymnasium as gym

        if self.is_discrete:
            return gym.spaces.Discrete(self.n)
        low, high = np.array(self.low, np.float32), np.array(self.high, np.float32)
        return gym.spaces.Box(low, high, dtype=np.float32)

    def to_attr(self) -> dict[str, Any]:
        """JSON: ``{"type": "discrete", "n": K}`` or
        ``{"type": "box", "low": [...], "high": [...]}``."""
        if self.is_discrete:
            return {"type": "discrete", "n": self.n}
        return {"type": "box", "low": list(self.low), "high": list(self.high)}

    @property
    def is_discrete(self) -> bool:
        return self.n > 0

    @property
    def dim(self) -> int:
        """Size of an action as a network input: K (one-hot) or the box's dimension."""
        return self.n if self.is_discrete else len(self.low)

    @property
    def dtype(self) -> np.dtype:
        """How datasets and replays store one action: int64 indices, or float32 vectors."""
        return np.dtype(np.int64 if self.is_discrete else np.float32)

    @property
    def shape(self) -> tuple[int, ...]:
        """Per-action array shape: ``()`` for an index, ``(d,)`` for a vector."""
        return () if self.is_discrete else (len(self.low),)

    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """``size`` uniformly random actions (the collection policy)."""
        if self.is_discrete:
            return rng.integers(self.n, size=size)
        low, high = np.asarray(self.low), np.asarray(self.high)
        return rng.uniform(low, high, size=(size, len(low))).astype(np.float32)

    def clip(self, actions: np.ndarray) -> np.ndarray:
        """Continuous actions clipped into the box (float32); discrete ones as they are."""
        if self.is_discrete:
            return actions
        return np.clip(actions, self.low, self.high).astype(np.float32)

    def contains(self, actions: np.ndarray) -> bool:
        """Whether every action of ``actions`` (N, *shape) lies in the space."""
        actions = np.asarray(actions)
        if self.is_discrete:
            return bool(len(actions) == 0 or (actions.min() >= 0 and actions.max() < self.n))
        finite = np.isfinite(actions).all()
        return bool(finite and (actions >= self.low).all() and (actions <= self.high).all())

    def describe(self) -> str:
        """``8 discrete actions`` or ``a box of 2 floats in [-1, 1] x [-1, 1]``."""
        if self.is_discrete:
            return f"{self.n} discrete actions"
        bounds = " x ".join(f"[{lo:g}, {hi:g}]" for lo, hi in zip(self.low, self.high, strict=True))
        return f"a box of {self.dim} floats in {bounds}"


def _float32_inward(bound, toward: float) -> list[float]:
    """``bound``'s values as float32 numbers, each moved one step ``toward`` the inside of the
    box where rounding to nearest took it outside (non-finite values pass through)."""
    wide = np.asarray(bound, dtype=np.float64).reshape(-1)
    with np.errstate(invalid="ignore", over="ignore"):
        narrow = wide.astype(np.float32)
        outside = narrow < wide if toward > 0 else narrow > wide
        narrow = np.where(outside, np.nextafter(narrow, np.float32(toward)), narrow)
    return [float(v) for v in narrow]
