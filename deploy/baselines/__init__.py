"""Helpers of ``dacs bench baselines`` (Stable-Baselines3 PPO and DQN on the
forward gait) that need neither torch nor SB3: the flat action wrapper and the
cost per performed step measured from an environment's ``info``."""
