"""Environments: single-robot tracking (Gymnasium) and the four-follower formation (PettingZoo)."""
