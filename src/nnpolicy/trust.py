"""Which saved bytes this installation wrote: an HMAC signature with a key kept outside folders.

A saved policy's approximate index is faiss's own serialisation, and faiss's reader was not
written for hostile bytes. A checksum in ``policy.json`` proves nothing (whoever forges the file
forges its checksum too), so an index file is handed to faiss only when its signature, made
with this installation's key, verifies; any other index is rebuilt from the buffer's keys,
which are plain arrays checked on loading.

The key is 32 random bytes in ``$NNPOLICY_KEY_FILE``, or else
``$XDG_DATA_HOME/nnpolicy/signing.key`` (``~/.local/share/nnpolicy/signing.key``), made on
first use, readable by its owner only. It never enters a saved folder.
"""

from __future__ import annotations

import hashlib
import hmac
import os
from pathlib import Path

from nnpolicy.errors import NNPolicyError

KEY_BYTES = 32


def key_path() -> Path:
    """Where this installation's signing key lives."""
    chosen = os.environ.get("NNPOLICY_KEY_FILE")
    if chosen:
        return Path(chosen)
    data = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(data) / "nnpolicy" / "signing.key"


def _key() -> bytes:
    """The signing key, made first if there is none (atomically: runs may start together)."""
    path = key_path()
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        fresh = path.with_name(f".{path.name}.{os.getpid()}")
        descriptor = os.open(fresh, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(descriptor, "wb") as handle:
            handle.write(os.urandom(KEY_BYTES))
            handle.flush()
            os.fsync(handle.fileno())
        try:
            os.link(fresh, path)  # fails if another run published its key first: use that one
        except FileExistsError:
            pass
        finally:
            fresh.unlink(missing_ok=True)
    key = path.read_bytes()
    if len(key) != KEY_BYTES:
        raise NNPolicyError(
            f"{path} holds {len(key)} bytes, not a {KEY_BYTES}-byte signing key; remove it and "
            "a new one is made (indexes saved with the old key are then rebuilt on loading)"
        )
    return key


def sign(data: bytes) -> str:
    """The hex HMAC-SHA256 of ``data`` under this installation's key."""
    return hmac.new(_key(), data, hashlib.sha256).hexdigest()


def signed_here(data: bytes, signature: object) -> bool:
    """Whether ``signature`` is this installation's signature of ``data``."""
    return isinstance(signature, str) and hmac.compare_digest(sign(data), signature)
