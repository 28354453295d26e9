"""Saving and loading policies as plain data: ``policy.json`` and ``buffer.npz`` (no pickle).

A saved folder may come from anywhere, so loading checks everything before using it: the
format, a checksum of the arrays, their dtypes and shapes, and the environment's spaces.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies.buffer import Buffer
from nnpolicy.policies.config import NNConfig

if TYPE_CHECKING:
    from nnpolicy.policies.base import NNPolicy

FORMAT = "nnpolicy-policy"
FORMAT_VERSION = 1
META_FILE = "policy.json"
ARRAYS_FILE = "buffer.npz"
ARRAY_DTYPES = {
    "observations": np.float64,
    "actions": np.float64,
    "rewards": np.float64,
    "lengths": np.int64,
}


def sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON so that a crash leaves either the old file or the new one, never half."""
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    os.replace(partial, path)


def save_policy(policy: NNPolicy, folder: Path) -> Path:
    """Write ``policy`` into ``folder`` (created if needed); returns the folder."""
    from nnpolicy import __version__

    folder.mkdir(parents=True, exist_ok=True)
    arrays = folder / ARRAYS_FILE
    partial = folder / (ARRAYS_FILE + ".partial.npz")
    np.savez(partial, **policy.buffer.state())  # type: ignore[arg-type]
    os.replace(partial, arrays)
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "nnpolicy_version": __version__,
        "kind": policy.kind,
        "env_id": policy.env_id,
        "env_kwargs": policy.env_kwargs,
        "observation_size": policy.observation_size,
        "action_size": policy.action_size,
        "config": policy.config.to_dict(),
        "iterations_done": policy.iterations_done,
        "env_steps": policy.env_steps,
        "buffer_sha256": sha256(arrays),
        "index": policy.index.describe(),
    }
    write_json_atomic(folder / META_FILE, meta)
    return folder


def read_meta(folder: Path) -> dict[str, Any]:
    """The checked contents of ``folder/policy.json``."""
    meta_path = folder / META_FILE
    if not folder.is_dir():
        raise NNPolicyError(f"{folder} is not a folder holding a saved policy")
    if not meta_path.is_file():
        raise NNPolicyError(f"{folder} holds no {META_FILE}: not a saved nnpolicy policy")
    try:
        meta = json.loads(meta_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise NNPolicyError(
            f"{meta_path} is not valid JSON ({error}); the file is damaged"
        ) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise NNPolicyError(f"{meta_path} is not an nnpolicy policy file")
    if meta.get("format_version") != FORMAT_VERSION:
        raise NNPolicyError(
            f"{meta_path} has format version {meta.get('format_version')}; this nnpolicy reads "
            f"version {FORMAT_VERSION}"
        )
    required = {
        "kind",
        "env_id",
        "env_kwargs",
        "observation_size",
        "action_size",
        "config",
        "iterations_done",
        "env_steps",
        "buffer_sha256",
    }
    missing = sorted(required - set(meta))
    if missing:
        raise NNPolicyError(f"{meta_path} lacks the fields {', '.join(missing)}")
    return meta


def read_arrays(folder: Path, meta: dict[str, Any]) -> dict[str, np.ndarray]:
    """The checked arrays of ``folder/buffer.npz``."""
    path = folder / ARRAYS_FILE
    if not path.is_file():
        raise NNPolicyError(f"{folder} holds no {ARRAYS_FILE}")
    if sha256(path) != meta["buffer_sha256"]:
        raise NNPolicyError(
            f"{path} does not match the checksum in {META_FILE}: it was changed or damaged"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as error:
        raise NNPolicyError(f"cannot read {path} as plain arrays ({error})") from None
    if set(arrays) != set(ARRAY_DTYPES):
        raise NNPolicyError(
            f"{path} holds arrays {sorted(arrays)}, expected {sorted(ARRAY_DTYPES)}"
        )
    for name, dtype in ARRAY_DTYPES.items():
        if arrays[name].dtype != dtype:
            raise NNPolicyError(f"{path}: {name} has dtype {arrays[name].dtype}, expected {dtype}")
    obs, act = meta["observation_size"], meta["action_size"]
    steps = int(arrays["lengths"].sum())
    expected = {"observations": (steps, obs), "actions": (steps, act), "rewards": (steps,)}
    for name, shape in expected.items():
        if arrays[name].shape != shape:
            raise NNPolicyError(f"{path}: {name} has shape {arrays[name].shape}, expected {shape}")
    if arrays["lengths"].ndim != 1 or np.any(arrays["lengths"] < 1):
        raise NNPolicyError(f"{path}: episode lengths must be a list of numbers >= 1")
    for name in ("observations", "actions", "rewards"):
        if not np.all(np.isfinite(arrays[name])):
            raise NNPolicyError(f"{path}: {name} holds NaN or infinite values")
    return arrays


def load_policy(folder: Path, env_id: str | None = None) -> NNPolicy:
    """Load and check a saved policy; ``env_id`` overrides the environment it was saved with."""
    from nnpolicy.policies import POLICY_CLASSES

    meta = read_meta(folder)
    arrays = read_arrays(folder, meta)
    if meta["kind"] not in POLICY_CLASSES:
        raise NNPolicyError(f"{folder}: unknown policy kind {meta['kind']!r}")
    config = NNConfig.from_dict(meta["config"])
    chosen = env_id or meta["env_id"]
    policy = POLICY_CLASSES[meta["kind"]](chosen, config, env_kwargs=meta["env_kwargs"])
    mismatches = [
        f"{what} size {saved} in the file but {actual} in {chosen}"
        for what, saved, actual in (
            ("observation", meta["observation_size"], policy.observation_size),
            ("action", meta["action_size"], policy.action_size),
        )
        if saved != actual
    ]
    if mismatches:
        raise NNPolicyError(f"{folder} does not fit the environment: " + "; ".join(mismatches))
    policy.buffer = Buffer.from_state(arrays)
    policy.rebuild_index()
    policy.iterations_done = int(meta["iterations_done"])
    policy.env_steps = int(meta["env_steps"])
    return policy
