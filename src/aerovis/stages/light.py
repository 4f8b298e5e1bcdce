"""`normalize_light`: undo the frame's colour cast, haze and exposure before colour masks.

Inputs: image. Outputs: image (a corrected copy; the decoded frame is left untouched) and
transmission (how much of the scene's light came through the haze, 1 when clear).
A fixed hue band is only as good as the light: a blue cast pulls red towards magenta, warm
tungsten light pushes orange and skin into red, haze washes saturation out and a dark frame
leaves too little of it to threshold. This stage estimates, per frame and from a sparse
sample of pixels, a black point (haze and flare lift every channel), the illuminant (white
balance) and the exposure, and applies all three as lookup tables (one, or one a tile).
All three act on linear light (the sRGB curve undone), where haze adds and light multiplies:
- black point: a low percentile of each pixel's darkest channel (haze lifts all channels),
  capped at `max_black_share` of the white. Haze is I = J t + A (1 - t): the black point is
  the airlight A (1 - t), and its share of the white gives the transmission t the later
  stages read (dehazing stretches noise by 1/t). `black_colour: darkest` removes it in the
  airlight's colour, that of the frame's darkest pixels (bluish haze, warm smog: one gray
  level leaves that colour on a red, which turns orange or magenta), with its green kept
  within `max_airlight_green` of its blue and red (haze scatters daylight, from bluish to
  warm: over grass the darkest pixels are the lawn, whose green taken for the haze's turns
  the sky magenta and a tan surface red); `tiles` sets it per
  tile, on a plane fitted under the darkest pixels of `black_cells` cells, for haze that
  thickens with distance across the frame (off by default: on the field renders it
  dehazed brick patches into deep reds more than it brought obstacles back). Only haze is
  removed: a black point under `haze_from_share` of the white is the scene's darkest surface
  (a brick, a wood floor in a bright room), and removing it would saturate that surface into
  something as red as the obstacle; above `haze_full_share` it is removed in full, in
  between in part;
- illuminant: the mean of the frame's least saturated `gray_share` of unclipped pixels
  (`gray_pixels`: under a cast they carry the cast, in a scene of lawn and sky they are the
  sky and the concrete, so the lawn does not tint the estimate as it tints gray world), or
  the mean of all of them (`gray_world`), or none. Pixels too dark to tell a colour (under
  4 % of the white, where 8-bit rounding tints them) are left out; pixels clipped in every
  channel (a wall blown out to white) count as neutral grays (`clipped_as_white`), so the
  floor left unclipped does not set the balance;
- exposure: a gain that brings a high percentile of the brightest channel to `white_level`,
  at most `max_gain`.
"""

from __future__ import annotations

from itertools import pairwise
from typing import Literal

import cv2
import numpy as np
from pydantic import Field

from aerovis.stages.base import FrameContext, Params, Stage, register

#: Fewer usable (unclipped, not black) pixels than this share: estimate from all of them.
MIN_USABLE_SHARE = 0.05
#: Linear light below which a pixel is too dark (and noisy) to tell the light's colour.
DARK_LINEAR = 0.003
#: ... and below this share of the frame's white: rounding to 8 bits tints a dark pixel (a
#: code value of 20 moves 5 % per step), so it would pass for the least saturated gray.
DARK_SHARE = 0.04
#: A pixel with a channel at or above this code value is clipped.
CLIPPED_LEVEL = 250


class NormalizeLightParams(Params):
    balance: Literal["gray_pixels", "gray_world", "none"] = Field(
        "gray_pixels",
        description="illuminant from the mean of the frame's least saturated unclipped pixels "
        "(gray_pixels), of all of them (gray_world), or none",
    )
    black_percentile: float = Field(
        0.5, ge=0, le=20,
        description="percentile of the pixels' darkest channel taken as black (0: off), %"
    )
    black_colour: Literal["darkest", "gray"] = Field(
        "gray",
        description="remove the black point in the colour of the frame's darkest pixels (a "
        "coloured airlight: bluish haze, warm smog), or as one gray level in every channel",
    )
    tiles: int = Field(
        1, ge=1, le=16,
        description="the black point is set per tile of a tiles x tiles grid (1: one for the "
        "frame)",
    )
    black_cells: int = Field(
        8, ge=2, le=32,
        description="cells per side whose darkest pixels the haze's trend across the frame "
        "is fitted to",
    )
    max_black_spread: float = Field(
        0.5, ge=0, le=4,
        description="a tile's black point rises at most this share above the frame's "
        "(0: one black point for the frame)",
    )
    max_airlight_green: float | None = Field(
        0.03, ge=0, le=1,
        description="the airlight's green at most this share off the mean of its blue and "
        "red (haze scatters daylight, bluish to warm; a green or magenta in the darkest "
        "pixels is their own surface's, a lawn's); null: as the darkest pixels show it",
    )
    max_black_share: float = Field(
        0.8, ge=0, lt=1, description="black point at most this share of the white"
    )
    haze_from_share: float = Field(
        0.08, ge=0, lt=1,
        description="a black point below this share of the white is a dark surface, not haze, "
        "and is kept (removing it would saturate the scene's darkest colour into a red)",
    )
    haze_full_share: float = Field(
        0.2, gt=0, le=1,
        description="a black point above this share of the white is haze, removed in full; "
        "in between, in part",
    )
    white_percentile: float = Field(
        99.0, gt=50, le=100, description="percentile of the brightest channel taken as white, %"
    )
    white_level: int = Field(235, ge=64, le=255, description="level the white is brought to")
    max_gain: float = Field(8.0, ge=1, le=64, description="largest brightness gain, ratio")
    max_channel_gain: float = Field(
        3.0, ge=1, le=16, description="largest white-balance gain of one channel, ratio"
    )
    gray_share: float = Field(
        0.1, gt=0, le=1, description="the least saturated share of the pixels taken as gray"
    )
    sample_step_px: int = Field(
        12, ge=1, le=64, description="estimate from every n-th pixel of every n-th row, px"
    )
    clipped_as_white: bool = Field(
        True,
        description="count pixels clipped in every channel as white for the balance (an "
        "over-exposed wall leaves only coloured surfaces unclipped, which would tint it)",
    )


def _illuminant(sample: np.ndarray, usable: np.ndarray, balance: str,
                gray_share: float, white_votes: int = 0) -> np.ndarray:
    """Mean colour of the light (B, G, R), from black-corrected linear sample pixels.

    `usable` marks the pixels with no clipped channel and some light: a clipped or black
    pixel says nothing about the light's colour. `white_votes` pixels clipped in every
    channel count as that many neutral grays."""
    pixels = sample[usable] if usable.mean() >= MIN_USABLE_SHARE else sample
    if balance != "gray_pixels":
        light = pixels.mean(axis=0)
        count = len(pixels)
    else:
        # The least saturated pixels of the frame stand for its grays: under a cast they
        # carry the cast's colour; in a scene of lawn and sky they are the sky and the
        # concrete, not the lawn a gray-world average would be pulled towards.
        top = _channel_max(pixels)
        saturation = (top - _channel_min(pixels)) / np.maximum(top, 1e-6)
        neutral = saturation <= _quantile(saturation, 100.0 * gray_share)
        light = pixels[neutral].mean(axis=0)
        count = int(neutral.sum())
    if white_votes:
        # A wall blown out to white was at least as bright in every channel: it votes for a
        # neutral light, so the few coloured surfaces left unclipped do not set the balance.
        light = (light * count + light.mean() * white_votes) / (count + white_votes)
    return light + 1e-6


def _channel_max(pixels: np.ndarray) -> np.ndarray:
    """Per-pixel largest channel of an (N, 3) array (numpy's axis-1 reduce is slow on 3)."""
    return np.maximum(np.maximum(pixels[:, 0], pixels[:, 1]), pixels[:, 2])


def _channel_min(pixels: np.ndarray) -> np.ndarray:
    """Per-pixel smallest channel of an (N, 3) array."""
    return np.minimum(np.minimum(pixels[:, 0], pixels[:, 1]), pixels[:, 2])


def _quantile(values: np.ndarray, percent: float, axis: int | None = None) -> np.ndarray:
    """The `percent` percentile (nearest rank) by partial sort: np.percentile's overhead
    would cost more than the rest of the stage."""
    n = values.shape[0] if axis == 0 else values.size
    k = min(n - 1, max(0, round(percent / 100.0 * (n - 1))))
    flat = values if axis == 0 else values.ravel()
    return np.partition(flat, k, axis=0)[k]


def _airlight_tint(sample: np.ndarray, percent: float,
                   max_green: float | None = None) -> np.ndarray:
    """The airlight's colour (B, G, R), scaled so its darkest channel is 1, from the frame's
    darkest pixels (the lowest `percent` by their brightest channel): a surface that reflects
    next to nothing shows only the haze in front of it, I = A * (1 - t), so these pixels'
    colour is the airlight's (bluish in daylight haze, warm in smog). Ranked by the brightest
    channel, not the darkest: a saturated blue patch is dark in red only and would tint it;
    and the same pixels give every channel (per-channel minima come from different objects)."""
    top = _channel_max(sample)
    colour = sample[top <= _quantile(top, percent)].mean(axis=0)
    if max_green is not None:
        middle = (colour[0] + colour[2]) / 2.0
        colour[1] = np.clip(colour[1], middle * (1.0 - max_green), middle * (1.0 + max_green))
    low = float(colour.min())
    return colour / low if low > 1e-6 else np.ones(3, np.float32)


def _haze_weight(share: float, start: float, full: float) -> float:
    """How much of the black point to remove, from its share of the white: none below
    `start`, all above `full`, linear in between."""
    if full <= start:
        return float(share >= full)
    return min(1.0, max(0.0, (share - start) / (full - start)))


def _to_linear(levels: np.ndarray) -> np.ndarray:
    """8-bit sRGB code values to linear light in 0..1 (the sRGB transfer curve)."""
    x = levels / 255.0
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def _to_srgb(linear: np.ndarray) -> np.ndarray:
    """Linear light in 0..1 to 8-bit sRGB code values (float)."""
    x = np.clip(linear, 0.0, 1.0)
    return 255.0 * np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


_LINEAR = _to_linear(np.arange(256, dtype=np.float64)).astype(np.float32)


def tile_bounds(size: int, tiles: int) -> list[tuple[int, int]]:
    """`tiles` nearly equal [start, stop) spans covering 0..size."""
    edges = np.linspace(0, size, min(tiles, size) + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in pairwise(edges)]


def _lower_plane(xs: np.ndarray, ys: np.ndarray, values: np.ndarray,
                 rounds: int = 3) -> np.ndarray:
    """Coefficients (a, b, c) of a plane v = a + b x + c y under the lower half of the
    points: refitted on the points at or below the previous fit, so cells holding only a
    bright surface (a wall with nothing dark on it) do not lift the haze estimate."""
    design = np.stack([np.ones_like(xs), xs, ys], axis=1)
    keep = np.ones(len(values), bool)
    coef = np.zeros(3)
    for _ in range(rounds):
        if keep.sum() < 3:
            break
        coef = np.linalg.lstsq(design[keep], values[keep], rcond=None)[0]
        residual = values - design @ coef
        keep = residual <= np.median(residual[keep])
    return coef


def black_levels(floor: np.ndarray, shape: tuple[int, int], step: int, darkest: float,
                 p: NormalizeLightParams) -> np.ndarray:
    """The black level of each tile (rows x cols), from the sample's darkest channels.

    Haze thickens with distance, so a black point taken over the whole frame leaves the
    far side hazy. Each of `black_cells` x `black_cells` cells gives its own low percentile
    of the darkest channel; a plane fitted under them is the haze's trend, evaluated at
    each tile's centre, and kept between the frame's level and `max_black_spread` above it
    (a plane does not follow a surface, so it cannot saturate one patch)."""
    rows, cols = (tile_bounds(n, p.tiles) for n in shape)
    flat = np.full((len(rows), len(cols)), darkest)
    if p.tiles == 1 or p.max_black_spread == 0:
        return flat
    height, width = (len(range(0, n, step)) for n in shape)
    grid = floor.reshape(height, width)
    xs, ys, values = [], [], []
    for y0, y1 in tile_bounds(height, p.black_cells):
        for x0, x1 in tile_bounds(width, p.black_cells):
            cell = grid[y0:y1, x0:x1]
            values.append(float(_quantile(cell, 2.0)))
            xs.append((x0 + x1) / 2.0 * step)
            ys.append((y0 + y1) / 2.0 * step)
    a, b, c = _lower_plane(np.array(xs) / shape[1], np.array(ys) / shape[0], np.array(values))
    centres_y = np.array([(r0 + r1) / 2.0 for r0, r1 in rows])[:, None] / shape[0]
    centres_x = np.array([(c0 + c1) / 2.0 for c0, c1 in cols])[None, :] / shape[1]
    plane = a + b * centres_x + c * centres_y
    return np.clip(plane, darkest, darkest * (1.0 + p.max_black_spread))


def light_tables(image: np.ndarray, p: NormalizeLightParams) -> tuple[np.ndarray, float]:
    """The (rows, cols, 256, 3) lookup tables that correct this frame, one a tile, and the
    haze's transmission: 1 less the removed black point's share of the white (1: clear).

    Haze adds light and a cast or an exposure multiplies it, in linear light, not in the
    camera's gamma-encoded values: subtracting a black point from code values would make
    every dark brown redder. So the sample is linearised, corrected there, and encoded back.
    The black point may differ from tile to tile (haze thickening with distance); the white
    balance and the exposure are the frame's.
    """
    step = p.sample_step_px
    shape = image.shape[:2]
    sampled = image[::step, ::step]
    codes = sampled.reshape(-1, 3)
    sample = _LINEAR[codes]
    rows, cols = (tile_bounds(n, p.tiles) for n in shape)
    black = np.zeros((len(rows), len(cols), 3), np.float32)
    transmission = 1.0
    if p.black_percentile > 0:
        # From the darkest channel of each pixel (haze lifts every channel by the airlight;
        # per-channel minima would come from different objects and tint the result).
        white_raw = float(_quantile(sample, p.white_percentile, axis=0).min())
        floor = _channel_min(sample)
        darkest = float(_quantile(floor, p.black_percentile))
        weight = _haze_weight(darkest / max(white_raw, 1e-6), p.haze_from_share,
                              p.haze_full_share)
        if weight > 0:
            levels = np.minimum(black_levels(floor, shape, step, darkest, p),
                                p.max_black_share * white_raw) * weight
            tint = _airlight_tint(sample, p.black_percentile, p.max_airlight_green) if (
                p.black_colour == "darkest") else np.ones(3, np.float32)
            black = (levels[..., None] * tint[None, None, :]).astype(np.float32)
            transmission = max(0.01, 1.0 - float(levels.mean()) / max(white_raw, 1e-6))
    # Each sample pixel loses its own tile's black.
    tile_of_row = np.searchsorted([r1 for _, r1 in rows], np.arange(0, shape[0], step), "right")
    tile_of_col = np.searchsorted([c1 for _, c1 in cols], np.arange(0, shape[1], step), "right")
    sample_black = black[tile_of_row[:, None], tile_of_col[None, :]].reshape(-1, 3)
    lifted = np.maximum(sample - sample_black, 0.0)
    if p.balance == "none":
        gains = np.ones(3, np.float32)
    else:
        top = _channel_max(lifted)
        dark = max(DARK_LINEAR, DARK_SHARE * float(_quantile(top, p.white_percentile)))
        usable = (_channel_max(codes) < CLIPPED_LEVEL) & (top > dark)
        votes = int(np.count_nonzero(_channel_min(codes) >= CLIPPED_LEVEL)) if (
            p.clipped_as_white) else 0
        light = _illuminant(lifted, usable, p.balance, p.gray_share, votes)
        gains = np.clip(light.mean() / light, 1.0 / p.max_channel_gain, p.max_channel_gain)
    brightest = _channel_max(lifted * gains)
    white = max(float(_quantile(brightest, p.white_percentile)), 1e-4)
    gain = min(float(_LINEAR[p.white_level]) / white, p.max_gain)
    tables = _to_srgb((_LINEAR[None, None, :, None] - black[:, :, None, :])
                      * (gains * gain)[None, None, None, :])
    return np.clip(tables + 0.5, 0, 255).astype(np.uint8), transmission


@register
class NormalizeLight(Stage):
    name = "normalize_light"
    summary = ("Per-frame black point (haze, in its colour, per tile), white balance and "
               "exposure as lookup tables; estimates the haze's transmission.")
    Params = NormalizeLightParams
    reads = ("image",)
    writes = ("image", "transmission")
    concurrent = True

    def process(self, ctx: FrameContext) -> None:
        image = ctx.image
        tables, ctx.transmission = light_tables(image, self.params)
        out = np.empty_like(image)
        # Each tile through its own three-channel table, written in place: as fast as one
        # table per plane with a split and a merge, which the tiles would need per tile.
        for i, (y0, y1) in enumerate(tile_bounds(image.shape[0], tables.shape[0])):
            for j, (x0, x1) in enumerate(tile_bounds(image.shape[1], tables.shape[1])):
                cv2.LUT(image[y0:y1, x0:x1], tables[i, j].reshape(256, 1, 3),
                        dst=out[y0:y1, x0:x1])
        ctx.image = out
