"""Stage 2, ``sarl fit-repr``: a dataset in, a trained and evaluated representation out.

Modules, in the order data flows through them:

- ``config.py``: ``ReprConfig``, hyperparameters of representation learning; defaults are the
  paper's Table 1 (no torch import);
- ``batching.py``: minibatches for stage 2, with distinct-frame dedup, shared by training and
  held-out evaluation;
- ``train.py``: the training loop, generic over every registered method;
- ``evaluate.py``: quantitative evaluation of a representation on the held-out split;
- ``stage.py``: stage 2 end to end: a dataset in, a trained and evaluated representation
  checkpoint out;
- ``api.py``: the public API of a trained representation (``Representation``,
  ``load_representation``).

This file imports nothing, so ``from sarl_cli.repr.config import ReprConfig`` stays free of torch.
"""
