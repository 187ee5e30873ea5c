"""A check that a saved figure shows data, not just its axes."""

import matplotlib.image

# Short test runs draw short paths: their trajectory figures are mostly arena and obstacles.
TRAJECTORY_COLOUR = 0.0005
# A tiny grid cell's figures hold a point or two per curve (one evaluation, short episodes).
SPARSE = 0.0002


def assert_drawn(path, min_colour_fraction=0.002):
    """The PNG is a real picture whose coloured marks (curves, paths, bars) cover at least
    `min_colour_fraction` of it: axes, ticks and text are grey, so a figure whose data went
    missing has next to no saturated pixels."""
    image = matplotlib.image.imread(path)[..., :3]
    assert image.shape[0] >= 200 and image.shape[1] >= 200, (path, image.shape)
    saturation = image.max(axis=-1) - image.min(axis=-1)
    coloured = float((saturation > 0.25).mean())
    assert coloured > min_colour_fraction, f"{path}: {coloured:.2%} coloured pixels"
