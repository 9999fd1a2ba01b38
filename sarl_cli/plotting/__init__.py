"""Figures drawn from saved artifacts only (checkpoints, datasets, curves); nothing trains here."""
