"""The method pages' generated blocks: each learned method's held-out metrics (from the committed
report of :data:`METHODS_SCALE`), its cost per epoch (from the measured table in
``docs/notes/performance.md``), and the methods' index table of what each learns (from the
registered method classes)."""

from __future__ import annotations

import re
from pathlib import Path

from sarl_cli.experiments.claims import committed_report
from sarl_cli.experiments.report_text import (
    docs_link,
    report_link,
    section,
    seeding,
    slug,
    snapshot_reason,
)
from sarl_cli.repr_config import LEARNED_METHODS

#: The representation methods with a docs page each (``docs/methods/NAME.md``).
METHOD_PAGES = {name: f"docs/methods/{name}.md" for name in LEARNED_METHODS}
#: The scale whose committed report's "Representations" section gives the method pages'
#: metrics, and the envs read from it.
METHODS_SCALE, METHOD_ENVS = "decisive", ("maze6", "maze14")
#: The section of a report with the representations' held-out metrics.
REPRESENTATIONS = "Representations (Fig. 5, 6 and 9)"
#: The page with the measured per-method epoch table the method pages quote, and the start
#: of its section's title.
PERFORMANCE_NOTES, COST_SECTION = "docs/notes/performance.md", "A maze14 representation epoch"
#: A method's loss terms (its ``losses`` keys) as the paper names and numbers them (the
#: equations numbered in order in the paper's arXiv LaTeX source).
LOSS_TERMS = {
    "transition": "L_T (Eq. 14)",
    "reward": "L_R (Eq. 15)",
    "contrastive": "L_c (Eq. 16)",
    "action": "L_δ (Eq. 18)",
    "reconstruction": "next-frame reconstruction",
}


def representation_table(report: str, env: str) -> tuple[list[str], dict[str, list[str]]]:
    """The held-out metrics table of ``env`` in a report's Representations section: its
    column names after ``method``, and each method's cells."""
    text = section(report, REPRESENTATIONS)
    found = re.search(rf"^### {re.escape(env)}\b.*?\n(.*?)(?=^### |\Z)", text, re.M | re.S)
    rows = [line for line in (found.group(1) if found else "").splitlines() if line.startswith("|")]
    if len(rows) < 2:
        return [], {}

    def cells(line: str) -> list[str]:
        return [cell.strip() for cell in line.strip().strip("|").split("|")]

    header = cells(rows[0])[1:]
    return header, {cells(row)[0]: cells(row)[1:] for row in rows[2:]}


def settings_of(report: str) -> dict[str, dict[str, str]]:
    """A report's settings table (``| setting | env | ... |``): each setting's value per env."""
    lines = report.splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith("| setting |")), None)
    if start is None:
        return {}
    envs = [cell.strip() for cell in lines[start].strip().strip("|").split("|")][1:]
    table = {}
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        table[cells[0]] = dict(zip(envs, cells[1:], strict=False))
    return table


def method_commands(report: str, method: str) -> list[str]:
    """The commands that make a method's representation of each of :data:`METHOD_ENVS` at the
    sizes a report's settings table gives (seed 0; ``sarl reproduce`` also passes its paths,
    precision and device)."""
    settings = settings_of(report)
    samples = settings.get("dataset transitions", {})
    epochs = settings.get("representation epochs", {})
    commands = []
    for env in METHOD_ENVS:
        if env in samples and env in epochs:
            commands += [
                f"sarl collect --env {env} --samples {samples[env]}",
                f"sarl fit-repr --method {method} --data datasets/{env}.zarr "
                f"--epochs {epochs[env]} --patience 0 --seed 0",
            ]
    return commands


def method_metrics(root: Path, method: str, where: str) -> str:
    """A method's held-out metrics on :data:`METHOD_ENVS` as the committed report of
    :data:`METHODS_SCALE` states them, with where they come from."""
    path = committed_report(METHODS_SCALE)
    report = (root / path).read_text() if (root / path).exists() else ""
    link = f"{report_link(METHODS_SCALE, where)}#{slug(REPRESENTATIONS)}"
    header: list[str] = []
    rows = []
    for env in METHOD_ENVS:
        columns, table = representation_table(report, env)
        header = header or columns
        cells = table.get(method, ["not in the report"])
        rows.append(f"| {env} | " + " | ".join(cells) + " |")
    if not header:
        return f"*{Path(path).name} has no {REPRESENTATIONS} section yet.*"
    reason = snapshot_reason(report)
    out = [
        f"Held-out metrics (split by episode), mean ± std over representation seeds, from the "
        f'"Representations" section of [{Path(path).name}]({link}) (`sarl reproduce --scale '
        f"{METHODS_SCALE}`). {seeding(report)}".rstrip(),
    ]
    if reason:
        out[0] += f" That report is a snapshot that cannot be re-rendered: {reason}"
    out += [
        "",
        "| env | " + " | ".join(header) + " |",
        "|---|" + "---|" * len(header),
        *rows,
    ]
    commands = method_commands(report, method)
    if commands:
        out += ["", "Each representation there, at the report's sizes (its settings table):", ""]
        out += ["```bash", *commands, "```"]
    return "\n".join(out)


def method_cost(root: Path, method: str, where: str) -> str:
    """A method's measured seconds per epoch from the per-method table of
    :data:`PERFORMANCE_NOTES`, with its data, precision and machine."""
    notes = (root / PERFORMANCE_NOTES).read_text() if (root / PERFORMANCE_NOTES).exists() else ""
    title = next(
        (line[3:] for line in notes.splitlines() if line.startswith(f"## {COST_SECTION}")), ""
    )
    block = re.search(r"```\n(.*?)```", section(notes, title), re.S) if title else None
    lines = block.group(1).splitlines() if block else []
    row = next((line.split() for line in lines if line.split()[:1] == [method]), None)
    machine = next((line for line in lines if line.startswith("machine: ")), "")
    if not lines or row is None:
        return f"*{PERFORMANCE_NOTES} has no measured epoch of {method} yet.*"
    setting = [part.strip() for part in lines[0].split(",")]
    env = setting[0].split("/")[-1]
    transitions = next((part for part in setting if part.endswith("transitions")), "")
    precision = setting[-1]
    seconds, minutes, ratio = row[1], row[3], row[5]
    where_notes = f"{docs_link(where, PERFORMANCE_NOTES)}#{slug(title)}"
    cpu = machine.removeprefix("machine: ").split(";")[0]
    return (
        f"**{seconds} s per epoch** on {env} ({transitions}, {precision}; an epoch is every "
        f"training step and the held-out evaluation), {ratio} the time of `sarl`; {minutes} "
        f"min for the paper's 100 epochs. Measured with `benchmarks/epoch_time.py` on {cpu} "
        f"([Performance measurements]({where_notes}))."
    )


def _probe_batch(space, frames: int = 6, size: int = 16):
    """A tiny minibatch of random frames and actions, enough to run a method's losses."""
    import torch

    from sarl_cli.methods.base import Batch

    generator = torch.Generator().manual_seed(0)
    ids = torch.arange(frames - 1)
    if space.is_discrete:
        action = torch.randint(space.n, (frames - 1,), generator=generator)
    else:
        action = torch.rand(frames - 1, space.dim, generator=generator) * 2 - 1
    return Batch(
        frames=torch.randint(256, (frames, size, size, 3), dtype=torch.uint8, generator=generator),
        obs_id=ids,
        next_obs_id=ids + 1,
        negative_id=(ids + 2) % frames,
        negative_valid=torch.ones(frames - 1, dtype=torch.bool),
        action=action,
        reward=torch.zeros(frames - 1),
    )


def method_capabilities() -> list[dict]:
    """What each learned method is, read from its registered class: built on 16×16 frames with
    4 discrete actions and with a 2-d box, and its losses run once on each (a method that fails
    to build or run on one reads "no" there)."""
    import torch

    from sarl_cli.actions import ActionSpace
    from sarl_cli.methods import METHODS
    from sarl_cli.repr_config import ReprConfig

    spaces = {"discrete": ActionSpace.discrete(4), "box": ActionSpace.box([-1, -1], [1, 1])}
    found = []
    for name in LEARNED_METHODS:
        cls = METHODS[name]
        built, terms = {}, {}
        for kind, space in spaces.items():
            torch.manual_seed(0)
            try:
                model = cls(cls.configure(ReprConfig(method=name), 2, space), (16, 16, 3), space)
                terms[kind] = [t for t in model.losses(_probe_batch(space)) if t != "total"]
                built[kind] = model
            except (ValueError, RuntimeError, NotImplementedError):
                continue
        model = next(iter(built.values()))
        encoder = getattr(model, "action_encoder", None)
        found.append(
            {
                "name": name,
                "summary": cls.summary,
                "latent_dim": model.config.latent_dim,
                "action_dim": model.config.action_dim if cls.has_action_encoder else None,
                "state_dependent": getattr(encoder, "state_dependent", None),
                "terms": next(iter(terms.values())),
                "discrete": "discrete" in built,
                "box": "box" in built,
                "latent_actions": cls.has_action_encoder,
                "plans": all(callable(getattr(model, n, None)) for n in ("transition", "reward")),
            }
        )
    return found


def methods_table(where: str = "docs/methods/index.md") -> str:
    """The methods × (state representation, action representation, discrete, continuous
    actions) table, with the losses and the policies each can serve."""

    def yes(flag: bool) -> str:
        return "yes" if flag else "no"

    rows = [
        "| method | state representation | action representation | losses | discrete actions "
        "| continuous actions | latent-action policies | `--algo plan` |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for m in method_capabilities():
        page = docs_link(where, METHOD_PAGES[m["name"]])
        if m["action_dim"] is None:
            action = "none: T̄ and R̄ take the env action (one-hot, or a box's raw vector)"
        elif m["state_dependent"]:
            action = f"ā = ψ_e(s̄, a) (dim {m['action_dim']}), decoded by δ_d"
        else:
            action = f"ā = ψ(a) (dim {m['action_dim']}, state-independent), decoded by δ_d"
        # L_c without L_T is jsae-c's hinge between encodings, not Eq. 16's on T̄'s prediction
        moved = "transition" not in m["terms"]
        losses = " + ".join(
            "L_c between encodings" if t == "contrastive" and moved else LOSS_TERMS.get(t, t)
            for t in m["terms"]
        )
        rows.append(
            f"| [`{m['name']}`]({page}) | s̄ = φ_e(o) (dim {m['latent_dim']}) | {action} "
            f"| {losses} | {yes(m['discrete'])} | {yes(m['box'])} | {yes(m['latent_actions'])} "
            f"| {yes(m['plans'])} |"
        )
    return "\n".join(rows)


def method_of(where: str) -> str | None:
    """The method a file is the page of (None for any other file)."""
    return next((name for name, page in METHOD_PAGES.items() if page == where), None)
