"""--precision auto|fp32|bf16: what auto picks on which hardware, the warning for emulated bf16,
what checkpoints record, old checkpoints' ``bf16`` flag, and the frozen encoder's precision.

Other CPUs are played by replacing :func:`sarl_cli.precision.cpu_features`, the one probe of
the CPU; a GPU by passing its :class:`~sarl_cli.precision.Hardware`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from policy_checkpoints import write_policy_checkpoint
from typer.testing import CliRunner

import sarl_cli
from sarl_cli import precision
from sarl_cli.cli import app
from sarl_cli.data import load_dataset
from sarl_cli.errors import UsageError
from sarl_cli.methods import ReprConfig
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.seed_status import group_status as policy_state
from sarl_cli.precision import CpuFeatures, Hardware, resolve_encoder_precision, resolve_precision
from sarl_cli.repr.status import representation_up_to_date

#: The development machines' CPUs, as their probes report them.
AVX2_EPYC = CpuFeatures("AVX2", onednn_bf16=False, avx512_bf16=False, amx_bf16=False)
AVX512_ONLY = CpuFeatures("AVX512", onednn_bf16=True, avx512_bf16=False, amx_bf16=False)
AVX512_BF16 = CpuFeatures("AVX512", onednn_bf16=True, avx512_bf16=True, amx_bf16=False)
AMX = CpuFeatures("AVX512", onednn_bf16=True, avx512_bf16=True, amx_bf16=True)


@pytest.fixture
def cpu(monkeypatch):
    """``cpu(features)`` makes the process see a CPU with these features."""

    def play(features: CpuFeatures) -> None:
        monkeypatch.setattr(precision, "cpu_features", lambda: features)

    return play


@pytest.mark.parametrize(
    ("features", "auto"),
    [(AVX2_EPYC, "fp32"), (AVX512_ONLY, "fp32"), (AVX512_BF16, "bf16"), (AMX, "bf16")],
)
def test_auto_is_bf16_only_where_the_cpu_has_bf16_units(cpu, features, auto):
    cpu(features)
    resolved = resolve_precision("auto", "cpu")
    assert resolved.used == auto and resolved.warning is None
    assert resolved.hardware.capability.startswith(features.capability)
    assert resolve_precision("fp32", "cpu").used == "fp32"


def test_explicit_bf16_where_emulated_warns_with_the_capability_and_the_cost(cpu):
    cpu(AVX2_EPYC)
    resolved = resolve_precision("bf16", "cpu")
    assert resolved.used == "bf16"  # it runs as asked
    assert "AVX2" in resolved.warning and "8.2x slower" in resolved.warning
    assert "304 s against 37 s" in resolved.warning
    cpu(AMX)
    assert resolve_precision("bf16", "cpu").warning is None


def test_a_gpu_without_bf16_units_gets_fp32_and_the_warning_names_it():
    old = Hardware("cuda:0", "Tesla T4", "compute capability 7.5", native_bf16=False)
    new = Hardware("cuda:0", "NVIDIA H100", "compute capability 9.0", native_bf16=True)
    assert resolve_precision("auto", "cuda", old).used == "fp32"
    assert "Tesla T4" in resolve_precision("bf16", "cuda", old).warning
    assert resolve_precision("auto", "cuda", new).used == "bf16"


#: The head of ``/proc/cpuinfo`` on two development machines a hypervisor names alike.
ZEN1_CPUINFO = ["processor\t: 0", "vendor_id\t: AuthenticAMD", "cpu family\t: 23",
                "model\t\t: 1", "model name\t: AMD EPYC", "flags\t\t: fpu avx2"]  # fmt: skip
ZEN3_CPUINFO = [line.replace("23", "25") for line in ZEN1_CPUINFO]


def test_the_cpu_is_named_with_its_family_and_model_so_alike_names_stay_apart(monkeypatch):
    named = {}
    for label, lines in (("zen1", ZEN1_CPUINFO), ("zen3", ZEN3_CPUINFO)):
        second = [line.replace("23", "99").replace("25", "99") for line in lines]
        monkeypatch.setattr(
            precision, "_cpuinfo_lines", lambda lines=lines, second=second: [*lines, "", *second]
        )
        named[label] = precision.cpu_model()
    assert named == {"zen1": "AMD EPYC, family 23 model 1", "zen3": "AMD EPYC, family 25 model 1"}
    only_name = [line for line in ZEN1_CPUINFO if not line.startswith(("cpu family", "model\t"))]
    monkeypatch.setattr(precision, "_cpuinfo_lines", lambda: only_name)  # e.g. a VM hiding them
    assert precision.cpu_model() == "AMD EPYC"


def test_unknown_precisions_are_refused():
    with pytest.raises(UsageError, match="precision must be one of auto, fp32, bf16"):
        ReprConfig(precision="fp16").validate()
    with pytest.raises(UsageError, match="encoder_precision"):
        PolicyConfig(encoder_precision="half").validate()


def _fit(store: Path, out: Path, *options: str):
    args = ["fit-repr", "--data", str(store), "--epochs", "1", "--batch-size", "128"]
    return CliRunner().invoke(app, [*args, "--out", str(out), *options])


def test_forced_bf16_on_an_avx2_cpu_warns_once_runs_and_is_recorded(cpu, tiny_maze_store, tmp_path):
    cpu(AVX2_EPYC)
    result = _fit(tiny_maze_store, tmp_path / "b.pt", "--precision", "bf16", "--quiet")
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.output.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "AVX2" in warnings[0] and "8.2x" in warnings[0]
    recorded = json.loads((tmp_path / "b.pt.json").read_text())
    assert recorded["config"]["precision"] == "bf16"
    assert recorded["precision"]["used"] == "bf16"
    assert recorded["precision"]["capability"] == "AVX2, no native bf16"
    assert recorded["precision"]["hardware"] == precision.cpu_model()
    auto = _fit(tiny_maze_store, tmp_path / "a.pt", "--quiet")  # the default: auto
    assert auto.exit_code == 0 and "warning" not in auto.output
    recorded = json.loads((tmp_path / "a.pt.json").read_text())
    assert (recorded["config"]["precision"], recorded["precision"]["used"]) == ("auto", "fp32")


def test_the_retired_bf16_flag_means_precision_bf16_and_cannot_contradict_it(tiny_maze_store):
    from sarl_cli.commands.fit_repr import precision_option

    assert precision_option("auto", None) == "auto"
    assert precision_option("auto", True) == "bf16"
    assert precision_option("fp32", False) == "fp32"
    result = _fit(tiny_maze_store, Path("never.pt"), "--no-bf16", "--precision", "bf16")
    assert result.exit_code == 2 and "--no-bf16 contradicts --precision bf16" in result.output
    assert "Traceback" not in result.output


@pytest.fixture(scope="module")
def checkpoint(tiny_maze_store, tmp_path_factory):
    """A 1-epoch sarl representation of the tiny maze, trained in fp32."""
    from sarl_cli.repr.stage import fit_representation

    out = tmp_path_factory.mktemp("precision") / "s.pt"
    config = ReprConfig(epochs=1, batch_size=128, precision="fp32")
    return fit_representation(tiny_maze_store, config, torch.device("cpu"), out, False).path


def _as_before_precision(path: Path, out: Path, bf16: bool) -> Path:
    """A copy of checkpoint ``path`` as sarl wrote it before ``precision``: a ``bf16`` flag."""
    payload = torch.load(path, weights_only=True)
    meta = payload["metadata"]
    del meta["config"]["precision"], meta["precision"], meta["compile"]
    meta["config"]["bf16"] = bf16
    torch.save(payload, out)
    out.with_name(out.name + ".json").write_text(json.dumps(meta))
    return out


def test_a_checkpoint_with_the_old_bf16_flag_loads_and_is_reused(
    checkpoint, tiny_maze_store, tmp_path
):
    frames = load_dataset(tiny_maze_store)["obs"][:20]
    expected = sarl_cli.load_representation(checkpoint).encode(frames)
    for bf16 in (True, False):
        old = _as_before_precision(checkpoint, tmp_path / f"old-{bf16}.pt", bf16)
        rep = sarl_cli.load_representation(old)
        assert rep.model.config.precision == ("bf16" if bf16 else "fp32")
        np.testing.assert_array_equal(rep.encode(frames), expected)
        # precision is how, not what: reproduce's `auto` reuses either
        config = ReprConfig(epochs=1, batch_size=128, precision="auto")
        assert representation_up_to_date(old, config, tiny_maze_store)
        assert not representation_up_to_date(old, config.replace(seed=1), tiny_maze_store)


def test_reproduce_reuses_policies_from_before_encoder_precision(tmp_path):
    config = PolicyConfig(algo="dqn", steps=100)
    recorded = config.to_dict()
    del recorded["encoder_precision"]  # as written before it existed
    meta = {
        "config": recorded,
        "inputs": {"representation": {"sha256": "r"}},
        "progress": {"complete": True},
    }
    write_policy_checkpoint(tmp_path / "seed-0" / "checkpoint.pt", meta)
    assert policy_state(tmp_path, 1, config, "r") == "done"
    assert policy_state(tmp_path, 1, config.replace(encoder_precision="bf16"), "r") == "done"
    assert policy_state(tmp_path, 1, config.replace(steps=50), "r") == "restart"


def test_a_bf16_frozen_encoder_holds_bf16_weights_and_gives_float32_latents(
    checkpoint, tiny_maze_store
):
    frames = load_dataset(tiny_maze_store)["obs"][:20]
    fp32 = sarl_cli.load_representation(checkpoint)
    bf16 = sarl_cli.load_representation(checkpoint, precision="bf16")
    assert (
        bf16.precision.used == "bf16" and bf16.model.encoder.head[0].weight.dtype == torch.bfloat16
    )
    latents = bf16.encode(frames)
    assert latents.dtype == np.float32
    scale = np.abs(fp32.encode(frames)).max()
    np.testing.assert_allclose(latents, fp32.encode(frames), atol=0.03 * scale)
    assert bf16.transition_delta(latents, np.zeros(20, int)).dtype == np.float32


def test_auto_frozen_encoder_is_fp32_even_on_amx(cpu, checkpoint):
    cpu(AMX)
    assert resolve_encoder_precision("auto", "cpu").used == "fp32"
    rep = sarl_cli.load_representation(checkpoint, precision="auto")
    assert rep.model.encoder.head[0].weight.dtype == torch.float32
    cpu(AVX2_EPYC)
    assert "AVX2" in resolve_encoder_precision("bf16", "cpu").warning
