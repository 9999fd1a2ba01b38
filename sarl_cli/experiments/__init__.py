"""The paper's reproduction as data: scales (TOML files of numbers and names), policy groups
by family (:mod:`.groups`), the claims as records (:mod:`.claims`), a task graph of a scale's
artifacts (:mod:`.tasks`, :mod:`.runner`), its report (:mod:`.report`), and ``sarl reproduce``
(:mod:`.driver`). Importing the package loads no torch: ``sarl --help`` reads the scales."""

from sarl_cli.experiments.scale import Scale, load_scale, scale_names

__all__ = ["Scale", "load_scale", "scale_names"]
