"""Reinforcement learning with stable-baselines3: policies, training with checkpoints, adapters."""
