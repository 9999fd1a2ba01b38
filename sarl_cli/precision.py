"""Which floating-point precision the hardware computes natively, and the one a stage runs in.

The one source of this choice for ``fit-repr``, ``fit-policy``'s frozen encoder and the
benchmarks. ``auto`` is bf16 autocast where the device has bf16 arithmetic units, else fp32:

- CUDA: ``torch.cuda.is_bf16_supported(including_emulation=False)`` (compute capability 8+);
- CPU: oneDNN reports bf16 (``torch.ops.mkldnn._is_mkldnn_bf16_supported()``) *and* the CPU
  has AVX512-BF16 or AMX-BF16 (ARM: oneDNN's report alone). oneDNN also "supports" bf16 on
  plain AVX-512 by converting to fp32, and PyTorch runs it, emulated, on AVX2: there bf16 is
  many times slower than fp32 (:data:`EMULATED_BF16_COST`).

An explicit ``bf16`` where it is not native runs anyway, after one warning line
(:attr:`Precision.warning`). This module imports torch only inside its functions, so the
torch-free config modules can import :data:`PRECISIONS`.
"""

from __future__ import annotations

import contextlib
import platform
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: What ``--precision`` accepts.
PRECISIONS = ("auto", "fp32", "bf16")
#: What emulated bf16 was measured to cost, for the warning (the guide's Performance page).
EMULATED_BF16_COST = (
    "measured 8.2x slower than fp32 on an AVX2-only AMD EPYC (304 s against 37 s for one "
    "mdp-h epoch on 2,000 robot3 transitions)"
)


@dataclass(frozen=True)
class CpuFeatures:
    """What the CPU probes report: ATen's vector capability (``AVX2``, ``AVX512``, ...),
    oneDNN's bf16 support, and the bf16 instruction sets that make it native."""

    capability: str
    onednn_bf16: bool
    avx512_bf16: bool
    amx_bf16: bool
    arm: bool = False

    @property
    def native_bf16(self) -> bool:
        return self.onednn_bf16 and (self.avx512_bf16 or self.amx_bf16 or self.arm)

    def describe(self) -> str:
        """``AVX512 with AMX-BF16``, ``AVX512, no native bf16``, ``AVX2, no native bf16``."""
        if not self.native_bf16:
            return f"{self.capability}, no native bf16"
        units = [
            name
            for name, has in (("AMX-BF16", self.amx_bf16), ("AVX512-BF16", self.avx512_bf16))
            if has
        ] or ["native bf16"]
        return f"{self.capability} with {' and '.join(units)}"


def cpu_features() -> CpuFeatures:
    """Probe this CPU (tests replace this function to play another CPU)."""
    import torch

    flags = getattr(torch.cpu, "get_capabilities", dict)()
    if not flags:  # older torch: the private probes, or /proc/cpuinfo
        flags = {
            "avx512_bf16": _probe("_is_avx512_bf16_supported"),
            "amx_bf16": _probe("_is_amx_tile_supported") and "amx_bf16" in _cpuinfo_flags(),
        }
    return CpuFeatures(
        capability=torch.backends.cpu.get_cpu_capability(),
        onednn_bf16=bool(torch.ops.mkldnn._is_mkldnn_bf16_supported()),
        avx512_bf16=bool(flags.get("avx512_bf16")),
        amx_bf16=bool(flags.get("amx_bf16")),
        arm=platform.machine().lower() in ("aarch64", "arm64"),
    )


def _probe(name: str) -> bool:
    import torch

    probe = getattr(torch.cpu, name, None)
    return bool(probe()) if probe is not None else False


def _cpuinfo_flags() -> set[str]:
    for line in _cpuinfo_lines():
        if line.startswith(("flags", "Features")):
            return set(line.partition(":")[2].split())
    return set()


def _cpuinfo_lines() -> list[str]:
    path = Path("/proc/cpuinfo")
    return path.read_text(errors="replace").splitlines() if path.exists() else []


def cpu_model() -> str:
    """The CPU's marketing name (``/proc/cpuinfo``'s model name) with its family and model
    numbers where the kernel gives them, else what Python knows. The numbers tell apart CPUs a
    hypervisor names alike: an AMD EPYC Zen 1 (family 23 model 1) and Zen 3 (family 25 model
    1) both read "AMD EPYC", though one is much slower than the other."""
    fields: dict[str, str] = {}
    for line in _cpuinfo_lines():
        if not line.strip():
            break  # the first processor's block is enough
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), " ".join(value.split()))
    name = fields.get("model name")
    if name is None:
        return platform.processor() or platform.machine() or "unknown CPU"
    if "cpu family" in fields and "model" in fields:
        return f"{name}, family {fields['cpu family']} model {fields['model']}"
    return name


@dataclass(frozen=True)
class Hardware:
    """The device a stage computes on: its name and what it computes natively."""

    device: str  # "cpu", "cuda:0"
    name: str  # the CPU model or the GPU name
    capability: str  # "AVX512 with AMX-BF16", "AVX2, no native bf16", "compute capability 9.0"
    native_bf16: bool

    def describe(self) -> str:
        return f"{self.name} ({self.capability})"


def probe_hardware(device: Any) -> Hardware:
    """What ``device`` (a torch.device or its name) is and whether it has native bf16."""
    import torch

    device = torch.device(device)
    if device.type == "cuda":
        index = device.index if device.index is not None else torch.cuda.current_device()
        major, minor = torch.cuda.get_device_capability(index)
        return Hardware(
            f"cuda:{index}",
            torch.cuda.get_device_name(index),
            f"compute capability {major}.{minor}",
            bool(torch.cuda.is_bf16_supported(including_emulation=False)),
        )
    features = cpu_features()
    return Hardware(str(device), cpu_model(), features.describe(), features.native_bf16)


@dataclass(frozen=True)
class Precision:
    """A resolved precision: what was asked, what runs, on what, and the warning if any."""

    requested: str
    used: str  # "fp32" or "bf16"
    hardware: Hardware
    warning: str | None = None

    @property
    def bf16(self) -> bool:
        return self.used == "bf16"

    def autocast(self):
        """bf16 autocast on the device when :attr:`used` is bf16, else a no-op context."""
        if not self.bf16:
            return contextlib.nullcontext()
        import torch

        device_type = "cuda" if self.hardware.device.startswith("cuda") else "cpu"
        return torch.autocast(device_type, dtype=torch.bfloat16)

    def record(self) -> dict[str, Any]:
        """What a checkpoint records: the precision used, as asked, and the hardware."""
        return {
            "requested": self.requested,
            "used": self.used,
            "device": self.hardware.device,
            "hardware": self.hardware.name,
            "capability": self.hardware.capability,
            "native_bf16": self.hardware.native_bf16,
        }


def check_precision(value: str, name: str = "precision") -> str:
    from sarl_cli.errors import UsageError

    if value not in PRECISIONS:
        raise UsageError(f"{name} must be one of {', '.join(PRECISIONS)}, got {value!r}")
    return value


def resolve_precision(requested: str, device: Any, hardware: Hardware | None = None) -> Precision:
    """``auto`` -> bf16 where ``device`` computes it natively, else fp32; ``fp32`` and
    ``bf16`` as asked, with a warning for bf16 that the device only emulates."""
    check_precision(requested)
    hardware = hardware or probe_hardware(device)
    if requested == "auto":
        return Precision(requested, "bf16" if hardware.native_bf16 else "fp32", hardware)
    warning = None
    if requested == "bf16" and not hardware.native_bf16:
        if hardware.device.startswith("cuda"):
            where, cost = f"{hardware.name} ({hardware.capability})", "slower than fp32"
        else:
            where, cost = f"this CPU ({hardware.capability})", EMULATED_BF16_COST
        warning = (
            f"warning: bf16 is emulated on {where}, {cost}; running it anyway "
            "(precision auto picks fp32 here)"
        )
    return Precision(requested, requested, hardware, warning)


def resolve_encoder_precision(
    requested: str, device: Any, hardware: Hardware | None = None
) -> Precision:
    """The precision of a frozen encoder (``fit-policy``, the Python API). ``auto`` is fp32
    everywhere: ``benchmarks/frozen_encoder.py`` measured bf16 no faster at 1 frame per call
    and 3-5x slower at 10, even on an AMX CPU (the frozen encoder's linear layers must give a
    frame the same latent whatever frames share the call, and the bf16 gemm of its first FC
    layer does not, so that layer runs one matrix-vector product per frame in bf16).
    ``bf16`` runs as asked, with :func:`resolve_precision`'s warning where it is emulated."""
    if requested == "auto":
        check_precision(requested)
        return Precision(requested, "fp32", hardware or probe_hardware(device))
    return resolve_precision(requested, device, hardware)
