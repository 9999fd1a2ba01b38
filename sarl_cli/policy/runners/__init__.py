"""Runners of seed groups that are not the RL loop: latent planning solves once from a dataset,
SB3 runs its own loop. Both evaluate with the engine's evaluator and write the same seed files
(:mod:`sarl_cli.policy.engine.seed_files`)."""
