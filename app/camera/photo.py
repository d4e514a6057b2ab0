"""Photo bytes -> a gray image, with the refusals a person can act on. CPU-bound: callers on
the server run it in a worker thread."""

from __future__ import annotations

import cv2
import numpy as np

MAX_BYTES = 25 * 1024 * 1024
MIN_SIZE = (640, 480)
SHARP_MIN = 0.1  # sharpness() of a photo in focus: 0.5-1; a blur of 5 px or more: under 0.1


class PhotoError(ValueError):
    """A photo that cannot be used: ``code`` for machines, the message says what to do."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code, self.message = code, message


def decode(data: bytes) -> np.ndarray:
    """The photo as a gray uint8 image; PhotoError when it is not one or is too small."""
    if len(data) > MAX_BYTES:
        raise PhotoError(
            "too_large",
            f"the upload is {len(data) / 1e6:.1f} MB; photos up to {MAX_BYTES // 2**20} MB are "
            "accepted: take it at 1280x720 to 4000x3000 as JPEG",
        )
    img = None
    if data:
        img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise PhotoError(
            "not_an_image",
            f"the upload ({len(data)} bytes) is not a JPEG or PNG image: upload the photo the "
            "camera took",
        )
    h, w = img.shape
    if w * h < MIN_SIZE[0] * MIN_SIZE[1]:
        raise PhotoError(
            "too_small",
            f"the photo is {w}x{h} pixels; at least {MIN_SIZE[0]}x{MIN_SIZE[1]} is needed "
            "(1280x720 is good): take it at the camera's full resolution, not a thumbnail",
        )
    return img


def sharpness(gray: np.ndarray) -> float:
    """Edge energy per contrast (quarter size, where sensor noise averages out): low for a
    blurred photo of the sheet (contrast, no edges), not for a plain dull scene."""
    small = cv2.resize(gray, (gray.shape[1] // 4, gray.shape[0] // 4), interpolation=cv2.INTER_AREA)
    small = small.astype(np.float32)
    return float(cv2.Laplacian(small, cv2.CV_32F).var() / max(float(small.var()), 1.0))
