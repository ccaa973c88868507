"""A bounded HTTP client for the live pages' tests: 127.0.0.1 only, a timeout per request, a byte
cap per response and a request budget."""

from __future__ import annotations

import urllib.request

TIMEOUT_S = 5.0  # per request
MAX_BYTES = 2 << 20  # per response
MAX_REQUESTS = 40  # per client


class BoundedClient:
    """GETs below ``url`` (which must be on 127.0.0.1) within the bounds above."""

    def __init__(self, url: str, max_requests: int = MAX_REQUESTS) -> None:
        assert url.startswith("http://127.0.0.1:"), url
        self.url, self.requests, self.max_requests = url, 0, max_requests

    def get(self, path: str) -> tuple[str, bytes]:
        """The content type and body of ``url + path``."""
        self.requests += 1
        assert self.requests <= self.max_requests, "the client's request budget is spent"
        with urllib.request.urlopen(self.url + path, timeout=TIMEOUT_S) as response:
            body = response.read(MAX_BYTES + 1)
        assert len(body) <= MAX_BYTES, f"{path}: more than {MAX_BYTES} bytes"
        return response.headers["Content-Type"], body
