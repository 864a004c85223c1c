"""Foundations every layer may use: the configuration, where files live, atomic writes, the pinned
numerical code paths, progress reporting, the registry shape, the code fingerprints and the notebooks' first cell.
"""
