"""Matplotlib figures, one module per pipeline stage (so that a figure change reruns only its stage).

Every function returns a Figure; :func:`gptd3.viz.figures.common.save_figure` writes it as a PNG.
"""
