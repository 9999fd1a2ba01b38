"""A scale's result figures, drawn from its records: the PCA panels of the five methods, maze14's
latent actions and transitions (from the points each fit's chain records), and each env's
learning curves (from the policy seeds' evaluations and episodes).

A figure is drawn once all its inputs are recorded, and redrawn only when the data it draws
changes: its JSON note names the chain records it read and the SHA-256 of that data, so a
re-render from the same records leaves the figure's files as they are.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sarl_cli.envs.registry import is_grid_maze
from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.groups import PolicyGroup
from sarl_cli.experiments.records import canonical
from sarl_cli.repr_config import LEARNED_METHODS

#: The points a figure's panel draws per fit, as ``sarl plot`` draws them.
MAX_POINTS = 5000
LATENT_KINDS = ("pca", "actions", "transitions")


@dataclass(frozen=True)
class Figure:
    """One result figure: its file name, its kind (a latent kind or ``curves``), and what it
    is drawn from: fits ``(env, method, seed)`` for a latent kind, policy groups for curves."""

    name: str
    kind: str
    fits: tuple[tuple[str, str, int], ...] = ()
    groups: tuple[PolicyGroup, ...] = ()


def figures(experiment: Experiment) -> list[Figure]:
    """The paper's result figures: PCA panels of the five methods, maze14's latent actions and
    transitions, and each env's learning curves."""
    scale, out = experiment.scale, []
    for env in scale.repr_envs:
        fits = tuple((env, method, 0) for method in LEARNED_METHODS)
        out.append(Figure(f"pca-{env}", "pca", fits))
    for kind in ("actions", "transitions") if "maze14" in scale.repr_envs else ():
        out.append(Figure(f"{kind}-maze14", kind, (("maze14", "sarl", 0),)))
    for env in scale.envs:
        out.append(Figure(f"curves-{env}", "curves", groups=tuple(experiment.policy_groups(env))))
    return out


def panel_kinds(experiment: Experiment, env: str, method: str, seed: int) -> list[str]:
    """The latent kinds a fit's chain records points of: those a figure draws of it."""
    fit = (env, method, seed)
    return [f.kind for f in figures(experiment) if f.kind in LATENT_KINDS and fit in f.fits]


def fit_points(experiment: Experiment, env: str, method: str, seed: int) -> dict[str, dict]:
    """Per kind of :func:`panel_kinds`, the fit's projected points as its record keeps them,
    computed from the checkpoint and its dataset in the work folder."""
    from sarl_cli.data import load_dataset
    from sarl_cli.plotting.latent import panel_of
    from sarl_cli.repr.api import load_representation

    kinds = panel_kinds(experiment, env, method, seed)
    if not kinds:
        return {}
    rep = load_representation(experiment.representation(env, method, seed))
    dataset = load_dataset(experiment.dataset(env))
    components = 2 if is_grid_maze(rep.metadata["env_id"]) else 3
    return {
        kind: panel_of(rep, dataset, kind, components, MAX_POINTS).to_record() for kind in kinds
    }


def _finite(values: np.ndarray) -> list:
    return [None if not np.isfinite(v) else float(v) for v in np.asarray(values, float).ravel()]


def curve_data(groups) -> dict:
    """What a curves figure draws, as JSON (its digest says whether it changed)."""
    return {
        "groups": [
            {
                "name": g.name,
                "env_id": g.env_id,
                "steps": _finite(g.steps),
                "curves": [_finite(c) for c in g.curves],
                "optimum": g.optimum,
            }
            for g in groups
        ]
    }


def drawn_from(note: Path) -> str | None:
    """The data digest a figure's note records (None: no note, or one from before)."""
    try:
        return json.loads(note.read_text()).get("data_sha256")
    except (OSError, ValueError):
        return None


def ready(run, figure: Figure) -> bool:
    """Whether every input of ``figure`` is recorded on the scale's current request."""
    if figure.kind == "curves":
        return all(run.seeds_complete(g) == run.scale.policy_seeds for g in figure.groups)
    return all(run.repr_up_to_date(*fit) for fit in figure.fits)


def draw_figures(run, out: Path) -> list[str]:
    """Draw each figure whose inputs are all recorded and whose data changed since it was
    last drawn into ``out``; returns the names of the figures drawn now."""
    from sarl_cli.plotting.curves import curves_figure, load_group
    from sarl_cli.plotting.latent import Panel, figure_for
    from sarl_cli.plotting.output import save_figure

    drawn = []
    for figure in figures(run):
        if not ready(run, figure):
            continue
        if figure.kind == "curves":
            groups = [load_group(run.policy_folder(g)) for g in figure.groups]
            data = curve_data(groups)
        else:
            records = [run.records[run.representation(*fit).stem] for fit in figure.fits]
            data = {"panels": [r["points"][figure.kind] for r in records]}
        digest = hashlib.sha256(canonical(data)).hexdigest()
        stem = Path(out) / figure.name
        png = stem.with_name(stem.name + ".png")
        if png.exists() and drawn_from(stem.with_name(stem.name + ".json")) == digest:
            continue
        if figure.kind == "curves":
            fig = curves_figure(groups)
        else:
            fig = figure_for([Panel.from_record(p) for p in data["panels"]])
        chains = sorted(names_of(run, figure))
        inputs = {
            "figure": figure.kind,
            "records": {name: run.store.digest(name) for name in chains},
            "data_sha256": digest,
        }
        save_figure(fig, stem, inputs, force=True)
        drawn.append(figure.name)
    return drawn


def names_of(run, figure: Figure) -> set[str]:
    """The chains a figure reads."""
    if figure.kind != "curves":
        return {run.representation(*fit).stem for fit in figure.fits}
    names = set()
    for group in figure.groups:
        for repr_seed, _ in run.seed_parts(group):
            names.add(run.representation(group.env, group.method, repr_seed).stem)
    return names
