"""The seed-group engine of RL learners: the training loop, replay, evaluation, each seed's
state and files, seed isolation, and the backends that run groups in processes or on Ray.

It knows agents only through :class:`~sarl_cli.policy.agents.protocol.Agent` and the
registry; what is not an RL learner (planning, SB3) runs beside it (:mod:`sarl_cli.policy.runners`)
and shares its evaluator and seed files.
"""
