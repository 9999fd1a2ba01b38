"""Stage 2, ``sarl fit-repr``: a dataset in, a trained and evaluated representation out.

Modules, in the order data flows through them:

- ``batching.py``: minibatches for stage 2, with distinct-frame dedup, shared by training and
  held-out evaluation;
- ``train.py``: the training loop, generic over every registered method;
- ``evaluate.py``: quantitative evaluation of a representation on the held-out split;
- ``stage.py``: stage 2 end to end: a dataset in, a trained and evaluated representation
  checkpoint out;
- ``api.py``: the public API of a trained representation (``Representation``,
  ``load_representation``);
- ``latent_cache.py``: the encodings of frames an env shows, cached by frame;
- ``latent_decoding.py``: how a latent action ā becomes an env action through δ_d.

Its hyperparameters, ``ReprConfig``, live in :mod:`sarl_cli.repr_config`, below the
methods that read them. This file imports nothing, so importing the package stays free of
torch.
"""
