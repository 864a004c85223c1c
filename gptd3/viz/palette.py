"""The one colour palette of the project: figures (matplotlib) and recordings (Rerun) both read it.

Every controller family and formation method has one colour; seeds of a family are shades of it
(:func:`shades`). A name without an entry gets a stable colour from a qualitative cycle, so a new
controller needs no edit here to be drawn. Colours are chosen to read on a white figure and on the
Rerun viewer's dark background alike.
"""

from __future__ import annotations

import colorsys
import zlib

COLORS: dict[str, str] = {
    # the scene
    "leader": "#4c9be8",
    "target": "#f0f0f0",
    "follower_1": "#ff9f1c",
    "follower_2": "#2ec4b6",
    "follower_3": "#e71d36",
    "follower_4": "#b388eb",
    # stage-1 controller families
    "pid": "#ff7f0e",
    "kanayama": "#9467bd",
    "td3_1": "#2ca02c",
    "td3_1_nominal": "#bcbd22",
    "td3_1_literal": "#17becf",
    "td3_residual": "#8c564b",
    "td3_1_mean": "#98df8a",
    "td3_1_posterior": "#5fb760",
    "td3_1_randomised": "#1b5e20",
    "td3_residual_mean": "#c49a6c",
    "td3_residual_posterior": "#a0522d",
    "td3_residual_randomised": "#5d3a1a",
    # formation methods
    "gptd3": "#d62728",
    "gptd3_no_action": "#e377c2",
    "ddpg": "#c49c94",
    "td3": "#f7b6d2",
    "classical": "#aaaaaa",
}
"""Hex colour by robot, controller family or formation method."""

_CYCLE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf")


def color_of(name: str) -> str:
    """Hex colour of a family, method or robot (a stable fallback for names without an entry)."""
    if name in COLORS:
        return COLORS[name]
    return _CYCLE[zlib.crc32(name.encode()) % len(_CYCLE)]  # str hash() changes between processes


def rgb(color: str) -> tuple[int, int, int]:
    """``#rrggbb`` -> ``(r, g, b)`` in 0..255 (Rerun's colour format)."""
    c = color.lstrip("#")
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


def shades(name: str, n: int) -> list[str]:
    """``n`` shades of a family's colour, from lighter to darker (one per seed); ``[colour]`` if n == 1."""
    base = color_of(name)
    if n <= 1:
        return [base]
    h, lum, s = colorsys.rgb_to_hls(*(v / 255 for v in rgb(base)))
    out = []
    for i in range(n):
        li = min(0.85, max(0.25, lum + 0.25 - 0.5 * i / (n - 1)))
        r, g, b = colorsys.hls_to_rgb(h, li, s)
        out.append(f"#{round(r * 255):02x}{round(g * 255):02x}{round(b * 255):02x}")
    return out
