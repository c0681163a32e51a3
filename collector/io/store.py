"""Where a build reads and writes: a local folder or any fsspec URL (``s3://``, ``gs://``,
``memory://``, ``file://``), and how such a URL is shown without the secrets it may carry."""

from __future__ import annotations

import re

#: ``scheme://user:secret@host``: the user information of a URL.
_USERINFO = re.compile(r"\b([a-zA-Z][\w+.-]*://)[^/@\s]+@")
#: A query parameter whose name says it carries a secret (a presigned URL's signature, a token).
_SECRET_QUERY = re.compile(
    r"([?&][^=&\s]*(?:secret|token|signature|credential|password|key)[^=&\s]*=)[^&\s]*",
    re.IGNORECASE,
)


def redact(text: str) -> str:
    """``text`` with the user information and secret query values of every URL in it replaced
    by ``***``: what dataset.json, stamps, reports, logs and error lines may show."""
    return _SECRET_QUERY.sub(r"\1***", _USERINFO.sub(r"\1***@", str(text)))
