"""Datasets of random interaction: the zarr schema, ``sarl collect`` and loading into RAM."""

from sarl_cli.data.load import Dataset, load_dataset, read_metadata

__all__ = ["Dataset", "load_dataset", "read_metadata"]
