"""Stage 1, ``sarl collect``: uniformly random interaction written to a zarr v3 store.

Actions are uniform over the env's :class:`~sarl_cli.actions.ActionSpace`: one of K discrete
actions, or a point of a bounded box (float32 vectors).

``n_envs`` mazes (or other batched envs; any other gymnasium env through its vector env, see
:mod:`~sarl_cli.data.gym_collect`) step together; rows are stored in step-major order
(step t of every stream, then step t+1), and ``episode`` ids group rows into trajectories. The
stored ``next_obs`` of a final step is the true last frame, never an auto-reset one. Same env,
kwargs, seed, size and ``n_envs`` give identical arrays.
"""

from __future__ import annotations

import datetime as dt
import shutil
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import zarr
from zarr.codecs import ZstdCodec

from sarl_cli.atomic import atomic_output, check_writable
from sarl_cli.console import SILENT, StageProgress
from sarl_cli.data.episode_ids import EpisodeIds
from sarl_cli.data.schema import (
    DATASET_STORE,
    SCHEMA_NAME,
    SCHEMA_VERSION,
    ContentHasher,
    field_layout,
)
from sarl_cli.envs.registry import ResolvedEnv
from sarl_cli.errors import UsageError
from sarl_cli.validation import format_bytes, integer
from sarl_cli.version import __version__

CHUNK_ROWS = 1024
DEFAULT_N_ENVS = 32


@dataclass(frozen=True)
class CollectConfig:
    """What ``sarl collect`` records in the store so a dataset can be regenerated exactly."""

    n_samples: int
    seed: int = 0
    n_envs: int = DEFAULT_N_ENVS
    #: Largest estimated store size to write; None: the free space on the output's disk.
    max_bytes: int | None = None

    def validate(self) -> None:
        integer("--samples", self.n_samples, minimum=1)
        integer("--seed", self.seed, minimum=0)
        integer("--n-envs", self.n_envs, minimum=1)
        if self.max_bytes is not None:
            integer("--max-bytes", self.max_bytes, minimum=1)


def estimate_store_bytes(layout: dict[str, tuple[str, tuple]], n_rows: int) -> int:
    """The uncompressed size of ``n_rows`` rows: an upper bound of the store on disk (zstd
    only shrinks it) and what the later stages hold in RAM when they load it."""
    row = sum(np.dtype(dtype).itemsize * int(np.prod(shape)) for dtype, shape in layout.values())
    return row * n_rows


def _existing_ancestor(path: Path) -> Path:
    path = Path(path).absolute()
    while not path.exists():
        path = path.parent
    return path


def check_size(out: Path, estimate: int, max_bytes: int | None) -> None:
    """Refuse, before any work, a store larger than ``max_bytes`` or than the free disk."""
    if max_bytes is not None:
        if estimate > max_bytes:
            raise UsageError(
                f"the store would take up to {format_bytes(estimate)} (uncompressed), more "
                f"than --max-bytes {format_bytes(max_bytes)}; lower --samples or raise it"
            )
        return
    free = shutil.disk_usage(_existing_ancestor(out.parent)).free
    if estimate > free:
        raise UsageError(
            f"the store would take up to {format_bytes(estimate)} (uncompressed), more than "
            f"the {format_bytes(free)} free beside {out}; lower --samples, or pass --max-bytes "
            "if you know it compresses to fit"
        )


class _ChunkedWriter:
    """Fills one chunk of rows at a time; full chunks are hashed and compressed off-thread.

    Fields are split over two writer lanes (``obs`` alone, everything else), each a
    single-thread pool, so the two image arrays compress in parallel while a lane still sees its
    fields' chunks in row order, as the fingerprint needs.
    """

    LANES = (("obs",), None)  # None: every field not named in an earlier lane

    def __init__(self, group: zarr.Group, layout: dict, n_rows: int) -> None:
        self.layout = layout
        self.n_rows = n_rows
        self.hasher = ContentHasher(layout)
        self.arrays = {
            name: group.create_array(
                name,
                shape=(n_rows, *shape),
                chunks=(CHUNK_ROWS, *shape),
                dtype=dtype,
                compressors=ZstdCodec(level=3),
                # Skips zarr's all-fill-value scan of every chunk, which costs more than zstd.
                config={"write_empty_chunks": True},
            )
            for name, (dtype, shape) in layout.items()
        }
        first = self.LANES[0]
        self._lanes = [first, tuple(name for name in layout if name not in first)]
        self._pools = [ThreadPoolExecutor(max_workers=1) for _ in self._lanes]
        self._pending: list[Future] = []
        self._new_buffer()
        self.written = 0  # rows handed to the buffer so far

    def _new_buffer(self) -> None:
        self._buf = {
            name: np.empty((CHUNK_ROWS, *shape), dtype=dtype)
            for name, (dtype, shape) in self.layout.items()
        }
        self._fill = 0

    def add(self, rows: dict[str, np.ndarray]) -> None:
        """Append rows (all fields, equal length); never more than the store holds."""
        count = min(len(rows["action"]), self.n_rows - self.written)
        done = 0
        while done < count:
            take = min(count - done, CHUNK_ROWS - self._fill)
            for name, buf in self._buf.items():
                buf[self._fill : self._fill + take] = rows[name][done : done + take]
            self._fill += take
            done += take
            if self._fill == CHUNK_ROWS or self.written + done == self.n_rows:
                self._flush(self.written + done - self._fill)
        self.written += count

    def _flush(self, start: int) -> None:
        while len(self._pending) >= 2 * len(self._lanes):  # bound memory to two chunks
            self._pending.pop(0).result()
        for pool, names in zip(self._pools, self._lanes, strict=True):
            self._pending.append(pool.submit(self._write, self._buf, names, start, self._fill))
        self._new_buffer()

    def _write(self, buf: dict, names: tuple[str, ...], start: int, fill: int) -> None:
        for name in names:
            rows = buf[name][:fill]
            self.hasher.update(name, rows)
            self.arrays[name][start : start + fill] = rows

    def close(self) -> None:
        """Wait for every chunk to land (re-raising a failed write)."""
        for future in self._pending:
            future.result()

    def __enter__(self) -> _ChunkedWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        # On an error, drop queued chunks but let running ones finish before the caller
        # removes the temporary store, so no thread writes into a deleted folder.
        for pool in self._pools:
            pool.shutdown(wait=True, cancel_futures=True)


def collect(
    env: ResolvedEnv,
    config: CollectConfig,
    out: Path,
    force: bool = False,
    progress: StageProgress = SILENT,
) -> dict:
    """Collect ``config.n_samples`` random transitions of ``env`` into a new store at ``out``.

    Returns the store's attributes; ``progress`` hears of the rows as they are written.
    """
    config.validate()
    from sarl_cli.provenance import code_record

    rng = np.random.default_rng(config.seed)
    if env.uses_batched_core:
        batch = env.make_batched(config.n_envs, rng)
        obs_shape, state_dim, actions = batch.obs_shape, batch.state().shape[1], batch.action_space
        state_source, state_keys = "info", None

        def run(writer, advance) -> int:
            return _run_random_policy(batch, env.max_episode_steps, rng, writer, advance)

    else:  # any other gymnasium env, or a sarl env through a frames recipe
        from sarl_cli.data.gym_collect import VectorSource

        source = VectorSource(env, config.n_envs, config.seed)
        facts = source.facts
        obs_shape, state_dim, actions = facts.obs_shape, facts.state_dim, facts.action_space
        state_source, state_keys = facts.state_source, facts.state_keys

        def run(writer, advance) -> int:
            return source.run(rng, writer, advance)

    layout = field_layout(obs_shape, state_dim, actions)
    check_size(out, estimate_store_bytes(layout, config.n_samples), config.max_bytes)
    check_writable(out, force, DATASET_STORE)
    progress.start(f"collect {env.env_id}", config.n_samples)
    with atomic_output(out, force, DATASET_STORE) as tmp:
        group = zarr.open_group(str(tmp), mode="w", zarr_format=3)
        with _ChunkedWriter(group, layout, config.n_samples) as writer:
            n_episodes = run(writer, progress.advance)
            writer.close()
        attrs = {
            "schema": SCHEMA_NAME,
            "schema_version": SCHEMA_VERSION,
            "env_id": env.env_id,
            "env_kwargs": env.kwargs,
            "max_episode_steps": env.max_episode_steps,
            "seed": config.seed,
            "n_envs": config.n_envs,
            "policy": "uniform-random",
            "n_transitions": config.n_samples,
            "n_episodes": n_episodes,
            "n_actions": actions.n,
            "action_space": actions.to_attr(),
            "obs_shape": list(obs_shape),
            "state_dim": state_dim,
            **env.obs.to_attrs(),
            "state_source": state_source,
            # the named pieces of a state flattened from a Dict observation, in order
            **({"state_keys": [list(key) for key in state_keys]} if state_keys else {}),
            "sarl_version": __version__,
            "code": code_record(),  # not fingerprinted: the same recipe gives the same data
            "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
            "complete": True,
        }
        attrs["fingerprint"] = writer.hasher.hexdigest(attrs)
        group.attrs.update(attrs)
    return attrs


def _run_random_policy(batch, max_steps: int, rng, writer: _ChunkedWriter, on_progress) -> int:
    """Step ``batch`` with uniform actions until the writer is full; returns the episode count."""
    n = batch.n_envs
    batch.reset()
    obs, state = batch.observe(), batch.state()
    elapsed = np.zeros(n, dtype=np.int64)
    episodes = EpisodeIds(n)
    while writer.written < writer.n_rows:
        action = batch.action_space.sample(rng, n)
        reward, terminated = batch.step(action)
        elapsed += 1
        truncated = (elapsed >= max_steps) & ~terminated
        next_obs, next_state = batch.observe(), batch.state()
        rows = {
            "obs": obs,
            "action": action,
            "reward": reward,
            "next_obs": next_obs,
            "terminated": terminated,
            "truncated": truncated,
            "episode": episodes.current,
            "state": state,
            "next_state": next_state,
        }
        episodes.write(writer, rows, on_progress)
        done = terminated | truncated
        if done.any():
            batch.reset(done)
            elapsed[done] = 0
            episodes.restart(done)
            next_obs, next_state = batch.observe(), batch.state()
        obs, state = next_obs, next_state
    return episodes.count
