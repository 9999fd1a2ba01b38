"""Any registered gymnasium env as a source of frames: its id, the user's wrappers, frames.

sarl learns from HWC uint8 frames, and discrete actions or a bounded box of them
(:class:`~sarl_cli.actions.ActionSpace`). A third-party env gets there in up to four recorded
steps, applied in this order on top of ``gymnasium.make(env_id, **kwargs)``:

1. the user's wrappers (``--wrapper module:Class``, each with its ``--wrapper-kwarg`` values);
2. ``--pixels``: the frame is ``render()`` in ``rgb_array`` mode, and the env's own observation,
   when it is a vector, becomes the ground-truth ``info["state"]``;
3. ``--obs-size``: frames resized with area averaging (antialiased) when shrinking, bilinear
   when growing;
4. ``--frame-stack K``: the last K frames side by side along channels
   (:mod:`~sarl_cli.envs.frame_stack`).

:class:`ObsSpec` is that recipe; the dataset records it (and every later stage rebuilds the env
from it with :func:`make_env`), so a representation and its policies see exactly the frames
the dataset holds. ``module:EnvId`` imports the module first, as ``gymnasium.make`` does.
"""

from __future__ import annotations

import importlib
import inspect
import json
import os
import re
import warnings
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from sarl_cli.actions import ActionSpace
from sarl_cli.envs import dmc
from sarl_cli.envs.action_repeat import ActionRepeat
from sarl_cli.envs.frame_stack import FrameStack
from sarl_cli.envs.frame_wrappers import ImageFrames, RenderedFrames
from sarl_cli.errors import SarlError, UsageError
from sarl_cli.validation import integer

#: The smallest frame side the paper's encoder takes (its 3x3 and 5x5 convolutions, unpadded).
MIN_FRAME_SIDE = 7
#: State sources a dataset records: ``info["state"]``, the env's vector observation, or none.
STATE_SOURCES = ("info", "observation", "none")


@dataclass(frozen=True)
class WrapperSpec:
    """One wrapper to apply: ``module:Class`` and its keyword arguments (JSON values)."""

    path: str
    kwargs: dict[str, Any] = field(default_factory=dict)

    def to_attr(self) -> dict[str, Any]:
        return {"class": self.path, "kwargs": dict(self.kwargs)}


@dataclass(frozen=True)
class ObsSpec:
    """How an env's observations become sarl's frames (recorded in every dataset)."""

    wrappers: tuple[WrapperSpec, ...] = ()
    pixels: bool = False
    obs_size: tuple[int, int] | None = None
    #: Frames per observation (:class:`~sarl_cli.envs.frame_stack.FrameStack`); 1: one.
    frame_stack: int = 1
    #: Env steps per agent step (:class:`~sarl_cli.envs.action_repeat.ActionRepeat`); 1: one.
    action_repeat: int = 1

    def __post_init__(self) -> None:
        integer("--frame-stack", self.frame_stack, minimum=1)
        integer("--action-repeat", self.action_repeat, minimum=1)

    @property
    def is_plain(self) -> bool:
        """True when the env is used as ``gymnasium.make`` returns it."""
        return (
            not self.wrappers
            and not self.pixels
            and self.obs_size is None
            and self.frame_stack == 1
            and self.action_repeat == 1
        )

    def to_attrs(self) -> dict[str, Any]:
        """The dataset attributes ``wrappers``, ``pixels``, ``obs_size``, ``frame_stack`` and
        ``action_repeat``."""
        return {
            "wrappers": [w.to_attr() for w in self.wrappers],
            "pixels": self.pixels,
            "obs_size": list(self.obs_size) if self.obs_size else None,
            "frame_stack": self.frame_stack,
            "action_repeat": self.action_repeat,
        }

    @classmethod
    def from_attrs(cls, attrs: dict[str, Any]) -> ObsSpec:
        """Read back :meth:`to_attrs` (absent keys: a plain env, as in schema v2 stores, and
        one frame per observation, as before v4)."""
        wrappers = tuple(
            WrapperSpec(w["class"], dict(w.get("kwargs", {}))) for w in attrs.get("wrappers") or []
        )
        size = attrs.get("obs_size")
        return cls(
            wrappers,
            bool(attrs.get("pixels", False)),
            tuple(size) if size else None,
            attrs.get("frame_stack", 1),
            attrs.get("action_repeat", 1),
        )


def split_module(env_id: str) -> tuple[str | None, str]:
    """``"minigrid:MiniGrid-Empty-8x8-v0"`` -> ``("minigrid", "MiniGrid-Empty-8x8-v0")``."""
    module, sep, name = env_id.partition(":")
    return (module, name) if sep else (None, env_id)


def _import(module: str, what: str):
    try:
        return importlib.import_module(module)
    except Exception as exc:  # any failure of the user's module is theirs to fix
        raise UsageError(f"cannot import module {module!r} of {what}: {_first_line(exc)}") from None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def gym_spec(env_id: str) -> gym.envs.registration.EnvSpec:
    """The registered spec of ``env_id`` (importing ``module:`` first), or one line saying why
    there is none."""
    module, name = split_module(env_id)
    if module:
        _import(module, f"--env {env_id}")
    if dmc.is_dmc(env_id):
        dmc.prepare()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return gym.spec(name)
    except gym.error.Error as exc:
        hint = "" if module else "; a third-party id needs its module first: --env module:EnvId"
        raise UsageError(f"unknown env {env_id!r}: {_first_line(exc)}{hint}") from None


def import_wrapper(path: str) -> type[gym.Wrapper]:
    """The class ``module:Class`` names, checked to be a ``gymnasium.Wrapper`` subclass before
    anything calls it: ``builtins:print`` or ``os:system`` is refused in one line, never run."""
    module, sep, name = path.partition(":")
    if not sep or not module or not name:
        raise UsageError(f"--wrapper expects module:Class, got {path!r}")
    obj = _import(module, f"--wrapper {path}")
    for part in name.split("."):
        obj = getattr(obj, part, None)
        if obj is None:
            raise UsageError(f"--wrapper {path}: module {module!r} has no {name!r}")
    if not (inspect.isclass(obj) and issubclass(obj, gym.Wrapper)):
        raise UsageError(f"--wrapper {path} is {_what(obj)}, not a gymnasium.Wrapper subclass")
    return obj


def _what(obj: object) -> str:
    """What a non-wrapper is, in a few words: ``a builtin function``, ``a class derived from
    Exception``, ``a module``."""
    if inspect.isclass(obj):
        if issubclass(obj, gym.Env):
            return "an env class (a gymnasium.Env)"
        bases = ", ".join(base.__qualname__ for base in obj.__bases__)
        return f"a class derived from {bases}"
    if inspect.ismodule(obj):
        return "a module"
    if inspect.isbuiltin(obj):
        return "a builtin function"
    if inspect.isroutine(obj):
        return "a function"
    return f"an object of type {type(obj).__qualname__}"


def _json_or_text(raw: str) -> Any:
    try:
        return json.loads(raw)
    except json.JSONDecodeError:
        return raw


def wrapper_specs(classes: list[str], kwarg_pairs: list[str]) -> tuple[WrapperSpec, ...]:
    """``--wrapper`` classes with their ``--wrapper-kwarg [WRAPPER.]key=value`` arguments.

    With one wrapper a plain ``key=value`` is its; with several, ``WRAPPER`` names which: its
    class name (``RGBImgObsWrapper.tile_size=8``) or its 1-based position (``1.tile_size=8``).
    The classes are only parsed here; :func:`import_wrapper` checks them.
    """
    kwargs: list[dict[str, Any]] = [{} for _ in classes]
    names = [c.rpartition(":")[2].rpartition(".")[2] for c in classes]
    for pair in kwarg_pairs:
        key, sep, raw = pair.partition("=")
        match = re.fullmatch(r"(?:([A-Za-z0-9_]+)\.)?([A-Za-z_][A-Za-z0-9_]*)", key)
        if not sep or match is None:
            raise UsageError(f"--wrapper-kwarg expects [WRAPPER.]key=value, got {pair!r}")
        target, name = match.groups()
        if not classes:
            raise UsageError(f"--wrapper-kwarg {pair!r} given without a --wrapper")
        if target is None:
            if len(classes) > 1:
                raise UsageError(
                    f"--wrapper-kwarg {pair!r}: say which of the {len(classes)} wrappers, "
                    f"e.g. {names[-1]}.{name}=... or {len(classes)}.{name}=..."
                )
            index = 0
        elif target.isdigit() and 1 <= int(target) <= len(classes):
            index = int(target) - 1
        elif names.count(target) == 1:
            index = names.index(target)
        else:
            raise UsageError(f"--wrapper-kwarg {pair!r}: no single --wrapper named {target!r}")
        kwargs[index][name] = _json_or_text(raw)
    return tuple(WrapperSpec(c, k) for c, k in zip(classes, kwargs, strict=True))


def parse_obs_size(text: str | None) -> tuple[int, int] | None:
    """``"48"`` -> (48, 48); ``"84x96"``, ``"84 96"`` or ``"84,96"`` -> (84, 96) as (H, W)."""
    if text is None:
        return None
    parts = re.split(r"[x, ]+", text.strip().lower())
    if not 1 <= len(parts) <= 2 or not all(p.isdigit() for p in parts):
        raise UsageError(f"--obs-size expects N or HxW (e.g. 48 or 84x96), got {text!r}")
    height, width = (int(parts[0]), int(parts[-1]))
    if min(height, width) < MIN_FRAME_SIDE:
        raise UsageError(f"--obs-size must be at least {MIN_FRAME_SIDE}, got {text!r}")
    return height, width


def _is_image(space: gym.Space) -> bool:
    return (
        isinstance(space, gym.spaces.Box)
        and space.dtype == np.uint8
        and (len(space.shape) == 2 or (len(space.shape) == 3 and 1 <= space.shape[2] <= 4))
    )


def _entry_point(env_id: str) -> str | None:
    """The registered entry point of ``env_id`` as text (None where it is not registered)."""
    try:
        entry = gym.spec(split_module(env_id)[1]).entry_point
    except gym.error.Error:
        return None
    return entry if isinstance(entry, str) else None


def make_base(env_id: str, kwargs: dict[str, Any], obs: ObsSpec) -> gym.Env:
    """``gymnasium.make`` (in ``rgb_array`` render mode under ``--pixels``) and the user's
    wrappers; bad kwargs and failing constructors are one line."""
    if dmc.is_dmc(env_id):  # also in worker processes, which never asked for the spec
        dmc.prepare()
    make_kwargs = dict(kwargs)
    if obs.pixels:
        if make_kwargs.get("render_mode", "rgb_array") != "rgb_array":
            raise UsageError("--pixels renders in render_mode='rgb_array'; drop render_mode")
        make_kwargs["render_mode"] = "rgb_array"
        if dmc.is_dmc(env_id):  # render at the size asked, not 240x320 then resized
            make_kwargs = dmc.render_kwargs(make_kwargs, obs.obs_size)
        elif dmc.is_gym_mujoco(_entry_point(env_id)):  # the same for gymnasium's MuJoCo
            make_kwargs = dmc.gym_mujoco_kwargs(make_kwargs, obs.obs_size)
        # Off-screen frames need no display: without this, pygame's SDL (classic control)
        # looks for one and prints "error: XDG_RUNTIME_DIR is invalid" among sarl's lines.
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the env checker's advice is not the user's error
            env = gym.make(env_id, **make_kwargs)
    except SarlError:  # a sarl env's own check of its kwargs
        raise
    except TypeError as exc:
        raise UsageError(f"bad env kwargs for {env_id}: {exc}") from None
    except Exception as exc:  # the env's own constructor: the user's code or data
        raise UsageError(f"cannot make {env_id}: {_first_line(exc)}") from None
    for spec in obs.wrappers:
        wrapper = import_wrapper(spec.path)
        try:
            env = wrapper(env, **spec.kwargs)
        except Exception as exc:
            raise UsageError(f"--wrapper {spec.path} failed: {_first_line(exc)}") from None
    return env


def make_env(
    env_id: str,
    kwargs: dict[str, Any],
    obs: ObsSpec,
    frame_shape: tuple[int, ...] | None = None,
) -> gym.Env:
    """The env sarl collects from and trains policies on: frames (H, W, C) uint8 (C times
    ``frame_stack`` channels), discrete or box actions. ``frame_shape`` is the rendered frame's
    shape under ``--pixels`` (found by :func:`probe` when not given)."""
    env = make_base(env_id, kwargs, obs)
    if obs.action_repeat > 1:  # beneath the renderer: one frame per agent step
        env = ActionRepeat(env, obs.action_repeat)
    if obs.pixels:
        if frame_shape is None:
            frame_shape = _rendered_shape(env, env_id)
        env = RenderedFrames(env, frame_shape)
    check_spaces(env, env_id, obs)
    if obs.obs_size is not None or len(env.observation_space.shape) == 2:
        env = ImageFrames(env, obs.obs_size)
    if obs.frame_stack > 1:
        env = FrameStack(env, obs.frame_stack)
    return env


def _rendered_shape(env: gym.Env, env_id: str) -> tuple[int, ...]:
    modes = env.unwrapped.metadata.get("render_modes", [])
    if "rgb_array" not in modes:
        raise UsageError(
            f"{env_id} does not render rgb_array frames for --pixels (its render_modes: {modes})"
        )
    try:
        env.reset(seed=0)
        frame = env.render()
    except Exception as exc:
        hint = dmc.render_hint() if dmc.is_dmc(env_id) else ""
        raise UsageError(
            f"{env_id} fails to render for --pixels: {_first_line(exc)}{hint}"
        ) from None
    if not isinstance(frame, np.ndarray) or frame.ndim != 3 or frame.shape[2] not in (1, 3, 4):
        got = type(frame).__name__ if not isinstance(frame, np.ndarray) else frame.shape
        raise UsageError(
            f"{env_id} does not render rgb_array frames for --pixels (render() gave {got})"
        )
    return tuple(int(d) for d in frame.shape)


def check_spaces(env: gym.Env, env_id: str, obs: ObsSpec) -> None:
    """Discrete actions ``0..n-1`` or a flat, bounded float box, and image observations, or
    one line naming the space and the fix."""
    ActionSpace.from_gym(env.action_space, env_id)
    space = env.observation_space
    if not _is_image(space):
        fix = (
            "pass --pixels to learn from its rendered frames, or a --wrapper that makes them "
            "images (minigrid: --wrapper minigrid.wrappers:RGBImgObsWrapper --wrapper "
            "minigrid.wrappers:ImgObsWrapper)"
        )
        raise UsageError(f"observations of {env_id} are {space}, not HWC uint8 images: {fix}")
    side = min(obs.obs_size or space.shape[:2])
    if side < MIN_FRAME_SIDE:
        raise UsageError(
            f"frames of {env_id} are {space.shape[:2]}, smaller than the encoder's "
            f"{MIN_FRAME_SIDE}x{MIN_FRAME_SIDE}; pass --obs-size"
        )


@dataclass(frozen=True)
class EnvFacts:
    """What one probe episode start tells about a wrapped env."""

    obs_shape: tuple[int, int, int]
    action_space: ActionSpace
    state_dim: int
    state_source: str
    frame_shape: tuple[int, ...] | None
    #: The named pieces of a state flattened from a Dict or Tuple observation (else None).
    state_keys: list[tuple[str, int]] | None = None


def probe(env_id: str, kwargs: dict[str, Any], obs: ObsSpec, seed: int = 0) -> EnvFacts:
    """Build the env once and reset it: its frame shape, actions and ground truth."""
    env = make_base(env_id, kwargs, obs)
    frame_shape = _rendered_shape(env, env_id) if obs.pixels else None
    env.close()
    env = make_env(env_id, kwargs, obs, frame_shape)
    try:
        _, info = env.reset(seed=seed)
    except Exception as exc:
        raise UsageError(f"{env_id} fails to reset: {_first_line(exc)}") from None
    state, keys = info.get("state"), None
    if state is None:
        source, dim = "none", 0
    else:
        rendered = _rendered_frames(env)
        vector = rendered is not None and rendered.vector_state
        source, dim = ("observation" if vector else "info"), int(np.asarray(state).size)
        if vector and rendered.state_layout != [("", dim)]:
            keys = rendered.state_layout
    actions = ActionSpace.from_gym(env.action_space, env_id)
    shape = tuple(int(d) for d in env.observation_space.shape)
    env.close()
    return EnvFacts(shape, actions, dim, source, frame_shape, keys)


def _rendered_frames(env: gym.Env) -> RenderedFrames | None:
    """The :class:`RenderedFrames` wrapper in ``env``'s stack, if any."""
    while isinstance(env, gym.Wrapper):
        if isinstance(env, RenderedFrames):
            return env
        env = env.env
    return None
