"""Map signatures: an HMAC-SHA256 of a map's digest under a team's secret key.

A map's SHA-256 digest (:mod:`viscompass.absolute.mapfile`) detects damage, not tampering: anyone
can recompute it. A team that wants to refuse maps it did not make shares a secret key among its
machines and sets ``VISCOMPASS_MAP_KEY`` to the key file's path. Then every map saved is signed
(the header's ``hmac_sha256``: HMAC-SHA256 of the digest, RFC 2104, with the key's id) and every
map loaded must carry a valid signature under that key; without the variable nothing changes.

A key file holds 32 random bytes as 64 hexadecimal digits (``viscompass map keygen FILE``, mode
0600). HMAC is symmetric: every machine that verifies can also sign, which fits one team's robots
and laptops; it is no public-key signature.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
from pathlib import Path

from ..atomic import atomic_writer
from ..errors import MapFormatError
from ..inputs import read_regular_file

#: The environment variable naming the key file; when set, maps are signed and verified.
MAP_KEY_ENV = "VISCOMPASS_MAP_KEY"
#: The header field of the signature, and the one of the signing key's id.
SIGNATURE_FIELD = "hmac_sha256"
KEY_ID_FIELD = "key_id"
_KEY_BYTES = 32
_MAX_KEY_FILE_BYTES = 4096


def key_id(key: bytes) -> str:
    """A short public name of ``key`` (the first 12 hex digits of its SHA-256): which key signed."""
    return hashlib.sha256(b"viscompass map key|" + key).hexdigest()[:12]


def read_key(path: str | Path) -> bytes:
    """The key in the key file ``path`` (hex digits, at least 16 bytes' worth)."""
    raw = read_regular_file(path, "map key file", MapFormatError, max_bytes=_MAX_KEY_FILE_BYTES)
    text = raw.decode("ascii", "replace").strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise MapFormatError(
            f"map key file {path} does not hold hexadecimal digits; make one with 'viscompass map keygen'"
        ) from None
    if len(key) < 16:
        raise MapFormatError(f"map key file {path} holds {len(key)} bytes, fewer than 16; make one with 'viscompass map keygen'")
    return key


def key_from_environment() -> bytes | None:
    """The key of the file ``VISCOMPASS_MAP_KEY`` names, or ``None`` when the variable is unset."""
    path = os.environ.get(MAP_KEY_ENV, "").strip()
    return read_key(path) if path else None


def write_new_key(path: str | Path) -> str:
    """Write a new random key to ``path`` (a new file, mode 0600); its id."""
    path = Path(path)
    if path.exists():
        raise MapFormatError(f"{path} exists already; a key is never overwritten (give a new name)")
    key = secrets.token_bytes(_KEY_BYTES)
    with atomic_writer(path, "w", encoding="ascii") as handle:
        os.fchmod(handle.fileno(), 0o600)
        handle.write(key.hex() + "\n")
    return key_id(key)


def signature(key: bytes, digest: str) -> str:
    """HMAC-SHA256 of the map digest ``digest`` under ``key``, hex."""
    return hmac.new(key, digest.encode("ascii"), hashlib.sha256).hexdigest()


def signature_fields(key: bytes, digest: str) -> dict[str, str]:
    """The header fields that sign a map of digest ``digest``."""
    return {SIGNATURE_FIELD: signature(key, digest), KEY_ID_FIELD: key_id(key)}


def verify(header: dict[str, object], digest: str, key: bytes, origin: str) -> None:
    """Refuse (:class:`MapFormatError`) a map whose header lacks a valid signature under ``key``."""
    found = header.get(SIGNATURE_FIELD)
    if not isinstance(found, str):
        raise MapFormatError(
            f"{origin} is not signed, and {MAP_KEY_ENV} asks for signed maps; sign it with "
            f"'viscompass map sign {origin}' if your team made it"
        )
    if not hmac.compare_digest(found, signature(key, digest)):
        signer = header.get(KEY_ID_FIELD)
        by = f"key {signer}" if isinstance(signer, str) and signer.isalnum() and len(signer) <= 16 else "another key"
        raise MapFormatError(
            f"{origin} is signed by {by}, not by your key {key_id(key)} (or was edited after signing); use a map your team made"
        )
