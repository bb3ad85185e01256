"""Clipping a velocity to a speed limit, in float32 without rounding past it (the wrapper's and the controllers')."""

import math

import numpy as np

__all__ = ["clip_norm"]


def clip_norm(vector: np.ndarray, max_norm: float) -> np.ndarray:
    """Scale ``vector`` (last axis) down so that its Euclidean norm is at most ``max_norm``, as float32.

    Vectors already inside the ball are returned unchanged (bit for bit, after the float32 cast). The float32
    result is guaranteed to have a norm ``<= max_norm`` when measured in float64 (components are nudged by
    one float32 ulp towards zero where rounding pushed it over), so an env that clips ``|u| > v_pref``
    leaves it untouched.

    :param vector: array of shape ``(..., d)``
    :param max_norm: radius of the ball (> 0)
    :return: float32 array of the same shape
    """
    vec = np.asarray(vector, dtype=np.float64)
    if vec.ndim == 1:  # one action: plain floats are several times faster than numpy for 2 numbers
        values = vec.tolist()
        norm_1d = math.sqrt(sum(v * v for v in values))
        if norm_1d > max_norm:
            scale_1d = max_norm / max(norm_1d, 1e-300)
            values = [v * scale_1d for v in values]
        single = np.array(values, dtype=np.float32)
        for _ in range(8):
            if math.sqrt(sum(v * v for v in single.tolist())) <= max_norm:
                break
            single = np.nextafter(single, np.float32(0.0))
        return single
    norm = np.sqrt(np.sum(vec * vec, axis=-1, keepdims=True))
    scale = np.where(norm > max_norm, max_norm / np.maximum(norm, 1e-300), 1.0)
    out = (vec * scale).astype(np.float32)
    for _ in range(8):
        out64 = out.astype(np.float64)
        over = np.sqrt(np.sum(out64 * out64, axis=-1, keepdims=True)) > max_norm
        if not np.any(over):
            break
        out = np.where(over, np.nextafter(out, np.float32(0.0)), out)
    return out
