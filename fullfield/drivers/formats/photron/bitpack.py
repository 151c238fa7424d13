"""12-bit packing of Photron ``.mraw`` files: 2 pixels in 3 bytes.

The bit stream is most significant bit first: for pixels ``a`` and ``b``
(12 bits each) the bytes are ``a[11:4]``, ``a[3:0] b[11:8]``, ``b[7:0]``.
The kernels are compiled with numba, release the GIL (so DIC worker threads
decode in parallel) and work on flat contiguous arrays.
"""
from __future__ import annotations

import numba
import numpy as np

from fullfield.drivers.errors import ArgumentError

__all__ = ["pack12", "unpack12"]


@numba.njit(cache=True, nogil=True)
def _unpack_kernel(src: np.ndarray, dst: np.ndarray, shift: int) -> None:  # pragma: no cover - compiled
    for i in range(src.size // 3):
        b0 = np.uint16(src[3 * i])
        b1 = np.uint16(src[3 * i + 1])
        b2 = np.uint16(src[3 * i + 2])
        dst[2 * i] = ((b0 << 4) | (b1 >> 4)) >> shift
        dst[2 * i + 1] = (((b1 & 15) << 8) | b2) >> shift


@numba.njit(cache=True, nogil=True)
def _pack_kernel(src: np.ndarray, dst: np.ndarray) -> None:  # pragma: no cover - compiled
    for i in range(src.size // 2):
        a = src[2 * i]
        b = src[2 * i + 1]
        dst[3 * i] = np.uint8(a >> 4)
        dst[3 * i + 1] = np.uint8(((a & 15) << 4) | (b >> 8))
        dst[3 * i + 2] = np.uint8(b & 255)


def unpack12(packed: np.ndarray, shift: int = 0) -> np.ndarray:
    """Decode 12-bit packed bytes into 16-bit pixels.

    Parameters
    ----------
    packed : numpy.ndarray of uint8, shape (..., 3 * m) or (..., m, 3)
        Packed bytes; the last axis (or last two) hold whole pixel pairs.
    shift : int
        Right shift applied to every pixel (moves Higher-side effective bits
        down to bit 0).

    Returns
    -------
    numpy.ndarray of uint16, shape (..., 2 * m)
        The pixels, in file order.
    """
    packed = np.ascontiguousarray(packed, dtype=np.uint8)
    if packed.ndim >= 2 and packed.shape[-1] == 3:
        lead, pairs = packed.shape[:-2], packed.shape[-2]
    else:
        if packed.ndim == 0 or packed.shape[-1] % 3:
            raise ArgumentError(f"12-bit packed data must hold whole 3-byte pixel pairs, got shape {packed.shape}")
        lead, pairs = packed.shape[:-1], packed.shape[-1] // 3
    out = np.empty(lead + (2 * pairs,), dtype=np.uint16)
    if out.size:
        _unpack_kernel(packed.reshape(-1), out.reshape(-1), shift)
    return out


def pack12(pixels: np.ndarray) -> np.ndarray:
    """Encode pixels of at most 12 bits into 12-bit packed bytes.

    Parameters
    ----------
    pixels : numpy.ndarray of integers, shape (...,) with an even total size
        Values in 0..4095 (checked by the caller); packed in C order.

    Returns
    -------
    numpy.ndarray of uint8, shape (3 * pixels.size // 2,)
        The packed bytes.
    """
    flat = np.ascontiguousarray(pixels, dtype=np.uint16).reshape(-1)
    if flat.size % 2:
        raise ArgumentError(f"12-bit packing needs an even number of pixels, got {flat.size}")
    out = np.empty(3 * (flat.size // 2), dtype=np.uint8)
    if out.size:
        _pack_kernel(flat, out)
    return out
