"""Stage 3, latent policies: TD3 in the latent action space and DQN, on frozen encoders."""
