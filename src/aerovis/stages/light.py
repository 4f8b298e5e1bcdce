"""`normalize_light`: undo the frame's colour cast, haze and exposure before colour masks.

Inputs: image. Outputs: image (a corrected copy; the decoded frame is left untouched).
A fixed hue band is only as good as the light: a blue cast pulls red towards magenta, warm
tungsten light pushes orange and skin into red, haze washes saturation out and a dark frame
leaves too little of it to threshold. This stage estimates, per frame and from a sparse
sample of pixels, a black point per channel (haze and flare lift every channel), the
illuminant (white balance) and the exposure, and applies all three as one lookup table:

All three act on linear light (the sRGB curve undone), where haze adds and light multiplies:
- black point: a low percentile of each pixel's darkest channel (haze lifts all channels),
  capped at `max_black_share` of the white. Only haze is removed: a black point under
  `haze_from_share` of the white is the scene's darkest surface (a brick, a wood floor in a
  bright room), and removing it would saturate that surface into something as red as the
  obstacle; above `haze_full_share` it is removed in full, in between in part;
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


def light_table(image: np.ndarray, p: NormalizeLightParams) -> np.ndarray:
    """The (1, 256, 3) lookup table that corrects this frame.

    Haze adds light and a cast or an exposure multiplies it, in linear light, not in the
    camera's gamma-encoded values: subtracting a black point from code values would make
    every dark brown redder. So the sample is linearised, corrected there, and encoded back.
    """
    step = p.sample_step_px
    codes = image[::step, ::step].reshape(-1, 3)
    sample = _LINEAR[codes]
    black = 0.0
    if p.black_percentile > 0:
        # One level for all channels, from the darkest channel of each pixel (haze lifts every
        # channel by the airlight; per-channel minima would come from different objects and
        # tint the result); the airlight's colour is left to the white balance.
        white_raw = float(_quantile(sample, p.white_percentile, axis=0).min())
        darkest = float(_quantile(_channel_min(sample), p.black_percentile))
        black = min(darkest, p.max_black_share * white_raw) * _haze_weight(
            darkest / max(white_raw, 1e-6), p.haze_from_share, p.haze_full_share)
    lifted = np.maximum(sample - black, 0.0)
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
    table = _to_srgb((_LINEAR[:, None] - black) * (gains * gain)[None, :])
    return np.clip(table + 0.5, 0, 255).astype(np.uint8).reshape(1, 256, 3)


@register
class NormalizeLight(Stage):
    name = "normalize_light"
    summary = "Per-frame black point, white balance and exposure, applied as one lookup table."
    Params = NormalizeLightParams
    reads = ("image",)
    writes = ("image",)
    concurrent = True

    def process(self, ctx: FrameContext) -> None:
        table = light_table(ctx.image, self.params)[0]
        # One single-channel table per plane is faster than OpenCV's three-channel LUT.
        planes = cv2.split(ctx.image)
        ctx.image = cv2.merge([cv2.LUT(plane, np.ascontiguousarray(table[:, i]))
                               for i, plane in enumerate(planes)])
