"""The policy algorithms, one module each, behind one small protocol (:mod:`.protocol`).

An agent is a learner on latent states for a group of seeds; the engine
(:mod:`sarl_cli.policy.engine`) knows agents only through that protocol and the registry
(:mod:`sarl_cli.policy.registry`), which names every algorithm. Losses are written once, with
autograd.
"""
