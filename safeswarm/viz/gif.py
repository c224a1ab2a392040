"""A GIF writer whose frames share one palette holding given colours exactly.

Used by the animations (:mod:`safeswarm.viz.animation`): Pillow's adaptive palette per frame
can merge the colours of link states that few pixels have.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.colors import to_rgb
from PIL import Image

__all__ = ["SharedPaletteGifWriter", "nearest_palette_index"]


class SharedPaletteGifWriter(PillowWriter):
    """Matplotlib's PillowWriter with one palette for all frames, holding ``colours`` exactly.

    Pillow gives each GIF frame its own adaptive palette of 256 colours, which can merge two
    colours that few pixels have into one: in a busy frame the near-breaking and the colliding
    links (and their legend entries) came out in the same colour. Here the palette is
    ``colours`` followed by the median-cut palette of up to 8 frames spread over the
    animation, and every pixel of every frame takes its nearest palette colour (least squared
    RGB distance, no dithering; :func:`nearest_palette_index`), so that a pixel drawn in one of
    ``colours`` keeps it exactly in every frame. The frames are written opaque (RGB).

    Parameters
    ----------
    colours : sequence of str
        Matplotlib colours (at most 64) the palette holds exactly.
    fps : int
        Frames per second.
    """

    _frames: list[Image.Image]  # PillowWriter's, one per frame grabbed

    def __init__(self, colours: Sequence[str], fps: int = 5) -> None:
        if len(colours) > 64:
            raise ValueError(f"colours: at most 64, got {len(colours)}")
        super().__init__(fps=fps)
        self.colours = tuple(colours)

    def finish(self) -> None:
        """Put every frame on the shared palette, then write the GIF."""
        frames = [frame.convert("RGB") for frame in self._frames]
        sample = frames[:: max(1, -(-len(frames) // 8))]
        width, height = sample[0].size
        sheet = Image.new("RGB", (width, height * len(sample)))
        for n, frame in enumerate(sample):
            sheet.paste(frame, (0, n * height))
        rest = 256 - len(self.colours)
        adaptive = sheet.quantize(rest, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        palette = np.vstack([
            np.round(255 * np.array([to_rgb(c) for c in self.colours])),
            np.reshape((adaptive.getpalette() or [])[: 3 * rest], (-1, 3)),
        ]).astype(np.uint8)  # fmt: skip
        self._frames = []
        for frame in frames:
            index = nearest_palette_index(np.asarray(frame), palette)
            indexed = Image.frombytes("P", frame.size, index.tobytes())
            indexed.putpalette(palette.ravel().tolist())
            self._frames.append(indexed)
        super().finish()


def nearest_palette_index(rgb: np.ndarray, palette: np.ndarray) -> np.ndarray:
    """Index (uint8) of the nearest colour of ``palette`` (K <= 256, 3) for each pixel of ``rgb``.

    Nearest by squared RGB distance, the first of equals; a pixel of a palette colour gets
    exactly that colour (Pillow's own mapping looks colours up at reduced precision, which
    can give a near blend instead). ``rgb`` is (..., 3) uint8; the result has its shape
    without the last axis.
    """
    flat = rgb.reshape(-1, 3).astype(np.int32)
    codes, inverse = np.unique(flat @ np.array([65536, 256, 1]), return_inverse=True)
    colours = np.stack([codes // 65536, codes // 256 % 256, codes % 256], axis=1)
    pal = palette.astype(np.int64)
    # |c - p|^2 less the |c|^2 of each row (the same for every p): (colours, K), no (., K, 3)
    distance = (pal**2).sum(axis=1) - 2 * colours.astype(np.int64) @ pal.T
    return distance.argmin(axis=1).astype(np.uint8)[inverse].reshape(rgb.shape[:-1])
