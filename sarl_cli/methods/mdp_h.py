"""``mdp-h``: an adaptation of plannable MDP homomorphisms (van der Pol et al. 2020, PRAE).

As ``d-mdp`` plus the contrastive hinge: loss L_T + L_R + L_c, one-hot (or a box's raw)
actions, no latent action space (the paper's DQN baseline uses this encoder).
"""

from __future__ import annotations

from sarl_cli.methods.d_mdp import DeepMDP
from sarl_cli.methods.registry import register


@register
class MdpHomomorphism(DeepMDP):
    name = "mdp-h"
    summary = "φ_e, one-hot a; L_T + L_R + L_c (van der Pol et al.)"
    contrastive = True
