"""Depth image decoders: raw integer depth images that are not plain ``value * depth_scale``.

Most RGB-D drivers publish 16-bit depth in millimetres (``depth_scale: 0.001``) or float
metres, which :class:`artmap.core.types.Frame` takes as they are. Some datasets store depth
differently; a decoder turns their raw values into plain units before ``depth_scale``
applies. Pick one by name (``depth_decoder`` in the recording config) or register your own:

    from artmap.io.depth import DEPTH_DECODERS
    DEPTH_DECODERS["mine"] = lambda raw: raw >> 2

Built in:

* ``linear`` (default): the values are already units of ``depth_scale``.
* ``sunrgbd``: SUN RGB-D's PNGs store millimetres rotated left by 3 bits
  (``stored = (mm << 3 | mm >> 13) & 0xFFFF``); rotating right by 3 gives millimetres.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from artmap.errors import ConfigError, InputError

RawDepth = npt.NDArray[np.uint16]
DepthDecoder = Callable[[RawDepth], RawDepth]


def _linear(raw: RawDepth) -> RawDepth:
    return raw


def _sunrgbd(raw: RawDepth) -> RawDepth:
    r = np.asarray(raw, dtype=np.uint16)
    return ((r >> np.uint16(3)) | (r << np.uint16(13))).astype(np.uint16)


#: decoders by name: raw uint16 image -> uint16 image in units of ``depth_scale``
DEPTH_DECODERS: dict[str, DepthDecoder] = {"linear": _linear, "sunrgbd": _sunrgbd}


def decode_depth(raw: RawDepth, decoder: str = "linear") -> RawDepth:
    """Apply the decoder registered as ``decoder`` to a (H, W) uint16 depth image.

    Raises:
        ConfigError: for an unknown decoder name.
        InputError: for an image that is not 2-D uint16.
    """
    try:
        fn = DEPTH_DECODERS[decoder]
    except KeyError:
        raise ConfigError(
            f"depth_decoder: unknown {decoder!r}; choose one of: {', '.join(sorted(DEPTH_DECODERS))}"
        ) from None
    arr = np.asarray(raw)
    if arr.ndim != 2 or arr.dtype != np.uint16:
        raise InputError(
            f"depth decoder {decoder!r}: expected a 2-D uint16 image, got {arr.dtype} {arr.shape}"
        )
    out = np.asarray(fn(arr))
    if out.shape != arr.shape:
        raise InputError(
            f"depth decoder {decoder!r} changed the image shape {arr.shape} -> {out.shape}"
        )
    return out
