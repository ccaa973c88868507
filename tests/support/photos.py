"""Small JPEGs carrying the XMP and EXIF attitude tags that drone cameras write."""

from __future__ import annotations

import io
import struct
from pathlib import Path

import numpy as np
from PIL import Image

NAMESPACES = {
    "drone-dji": "http://www.dji.com/drone-dji/1.0/",
    "drone-parrot": "http://www.parrot.com/drone-parrot/1.0/",
    "Camera": "http://pix4d.com/camera/1.0",
}
XMP_ID = b"http://ns.adobe.com/xap/1.0/\x00"


def xmp_packet(attributes: dict[str, str]) -> bytes:
    """An XMP packet with one rdf:Description holding ``attributes`` (``"drone-dji:GimbalYawDegree": "+12.30"``)."""
    xmlns = " ".join(f'xmlns:{p}="{uri}"' for p, uri in NAMESPACES.items())
    attrs = " ".join(f'{k}="{v}"' for k, v in attributes.items())
    return (
        '<?xpacket begin="\ufeff" id="W5M0MpCehiHzreSzNTczkc9d"?>'
        '<x:xmpmeta xmlns:x="adobe:ns:meta/"><rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
        f'<rdf:Description rdf:about="" {xmlns} {attrs}/></rdf:RDF></x:xmpmeta><?xpacket end="w"?>'
    ).encode()


def photo_jpeg(
    path: Path,
    attributes: dict[str, str] | None = None,
    *,
    direction: float | None = None,
    taken: str | None = None,
    pixels: np.ndarray | None = None,
) -> Path:
    """Write a JPEG at ``path`` (``pixels``, RGB or grey, or 32x24 noise) with XMP ``attributes``,
    EXIF ``GPSImgDirection`` and ``DateTimeOriginal``."""
    if pixels is None:
        pixels = (np.random.default_rng(0).random((24, 32, 3)) * 255).astype(np.uint8)
    exif = Image.Exif()
    if direction is not None:
        exif.get_ifd(0x8825)[17] = direction
    if taken is not None:
        exif.get_ifd(0x8769)[36867] = taken
    out = io.BytesIO()
    Image.fromarray(pixels).save(out, "JPEG", exif=exif.tobytes(), quality=95)
    data = out.getvalue()
    if attributes:  # an APP1 XMP segment right after SOI, as cameras write it
        payload = XMP_ID + xmp_packet(attributes)
        data = data[:2] + b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload + data[2:]
    path.write_bytes(data)
    return path
