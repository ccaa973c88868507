"""Light levels of the UAV sequences: exposure, sensor gain and the noise that goes with them; lens and codec.

The paper's illumination levels +++, ++, + (bright, medium, dark). Less light means fewer
photons; the camera's auto exposure makes up part of it with analogue gain (ISO) and a longer
exposure time, so a darker sequence is darker *and* noisier, and blurs more when turning.

Noise model (per pixel and channel, in grey levels): with ``N = exposure * I * q`` photo-electrons
for scene value ``I`` (0-255 at base exposure) and ``q`` electrons per grey level at base gain,
the output is ``gain * (N + shot + read) / q`` with Poisson shot noise (Gaussian, variance
``N``) and Gaussian read noise ``READ_NOISE_E``; clipped and rounded to uint8.

:class:`SensorEffects` adds what a consumer camera does beyond that: lens vignetting (a fixed
radial fall-off that does *not* move with the ground, so it pulls image-based estimates towards
zero motion), a slightly soft lens, auto exposure hunting (a slow gain wander) and JPEG
compression of every frame (8x8 block artefacts on the fine texture the trackers use).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

#: Electrons per grey level at base gain (a full scale of about 7650 e-, a small CMOS sensor).
ELECTRONS_PER_LEVEL = 30.0
#: Read noise, electrons.
READ_NOISE_E = 4.0


@dataclass(frozen=True)
class LightLevel:
    """One illumination level: relative photon count, sensor gain, exposure time (s)."""

    name: str
    exposure: float
    gain: float
    exposure_s: float

    @property
    def brightness(self) -> float:
        """Mean output level relative to the bright level (exposure x gain)."""
        return self.exposure * self.gain

    def noise_sigma(self, level: float) -> float:
        """Noise standard deviation (grey levels) at output grey level ``level``."""
        return float(np.sqrt(self.gain * level / ELECTRONS_PER_LEVEL + (self.gain * READ_NOISE_E / ELECTRONS_PER_LEVEL) ** 2))


#: The paper's +++, ++ and +: mean brightness 1.0, 0.6, 0.32 with noise growing as light falls.
LIGHTS: dict[str, LightLevel] = {
    "bright": LightLevel("bright", exposure=1.0, gain=1.0, exposure_s=0.002),
    "medium": LightLevel("medium", exposure=0.2, gain=3.0, exposure_s=0.006),
    "dark": LightLevel("dark", exposure=0.04, gain=8.0, exposure_s=0.016),
}


@dataclass(frozen=True)
class SensorEffects:
    """Lens and codec effects: ``vignetting`` (light lost at the image corners, 0-1), ``lens_sigma``
    (Gaussian blur, pixels), ``exposure_wander`` (peak relative gain change, at 0.05-0.3 Hz) and
    ``jpeg_quality`` (0 = not compressed)."""

    vignetting: float = 0.0
    lens_sigma: float = 0.0
    exposure_wander: float = 0.0
    jpeg_quality: int = 0


#: Sensor profiles by name; ``clean`` is the default and keeps the frames of earlier versions.
SENSORS: dict[str, SensorEffects] = {
    "clean": SensorEffects(),
    "consumer": SensorEffects(vignetting=0.35, lens_sigma=0.7, exposure_wander=0.15, jpeg_quality=80),
}


def vignette(size: tuple[int, int], strength: float) -> NDArray[np.float32]:
    """Relative illumination (1 at the centre, ``1 - strength`` at the corners) of an image of ``size`` (w, h).

    The ``cos^4`` law of a thin lens, scaled so that the corners lose ``strength`` of the light.
    """
    w, h = size
    x = (np.arange(w, dtype=np.float32) - (w - 1) / 2.0)[None, :]
    y = (np.arange(h, dtype=np.float32) - (h - 1) / 2.0)[:, None]
    r2 = (x * x + y * y) / np.float32(((w - 1) / 2.0) ** 2 + ((h - 1) / 2.0) ** 2)
    # cos^4(atan(k r)) = 1 / (1 + k^2 r^2)^2; k chosen so that the corners (r = 1) get 1 - strength
    k2 = (1.0 / max(1.0 - strength, 1e-3)) ** 0.5 - 1.0
    return (1.0 / (1.0 + np.float32(k2) * r2) ** 2).astype(np.float32)


def compress(image: NDArray[np.uint8], quality: int) -> NDArray[np.uint8]:
    """``image`` encoded as JPEG at ``quality`` and decoded again (unchanged for quality 0)."""
    if quality <= 0:
        return image
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover
        raise RuntimeError("cannot encode a frame as JPEG")
    return cast(NDArray[np.uint8], cv2.imdecode(data, cv2.IMREAD_UNCHANGED))


def expose(
    scene: NDArray[np.float32], light: LightLevel, seed: int, shade: NDArray[np.float32] | None = None
) -> NDArray[np.uint8]:
    """Sensor output (uint8) for ``scene`` (float32 BGR, grey levels at base exposure) at ``light``.

    ``shade`` (float32, one channel) scales the light per pixel (cloud shadows). The Gaussian
    draws use OpenCV's generator seeded with ``seed`` right before (about five times faster
    than numpy's here); note that this reseeds OpenCV's RNG of the calling thread.
    """
    if shade is None:
        signal = scene * np.float32(light.brightness)
    else:
        signal = cv2.multiply(scene, cv2.merge([shade, shade, shade]), scale=light.brightness)
    read = light.gain * READ_NOISE_E / ELECTRONS_PER_LEVEL
    variance = cv2.addWeighted(signal, light.gain / ELECTRONS_PER_LEVEL, signal, 0.0, read * read)
    noise = np.empty(signal.shape, np.float32)
    cv2.setRNGSeed(int(seed))
    cv2.randn(noise.reshape(signal.shape[0], -1), 0.0, 1.0)  # type: ignore[call-overload]  # cv2 stub: mean/stddev are scalars too
    return cast(NDArray[np.uint8], cv2.add(signal, cv2.multiply(cv2.sqrt(variance), noise), dtype=cv2.CV_8U))
