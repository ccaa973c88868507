"""Light levels of the UAV sequences: exposure, sensor gain and the noise that goes with them.

The paper's illumination levels +++, ++, + (bright, medium, dark). Less light means fewer
photons; the camera's auto exposure makes up part of it with analogue gain (ISO) and a longer
exposure time, so a darker sequence is darker *and* noisier, and blurs more when turning.

Noise model (per pixel and channel, in grey levels): with ``N = exposure * I * q`` photo-electrons
for scene value ``I`` (0-255 at base exposure) and ``q`` electrons per grey level at base gain,
the output is ``gain * (N + shot + read) / q`` with Poisson shot noise (Gaussian, variance
``N``) and Gaussian read noise ``READ_NOISE_E``; clipped and rounded to uint8.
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
