"""Saving and loading policies as plain data: ``policy.json`` and the files it names (no pickle).

A saved folder may come from anywhere, so loading checks everything before using it: the
format, a checksum of the arrays, their dtypes and shapes, and the environment's spaces.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from nnpolicy import trust
from nnpolicy.errors import NNPolicyError
from nnpolicy.files import partial_name, remove, remove_partials, replace, write_json_atomic
from nnpolicy.index.approximate import APPROXIMATE
from nnpolicy.policies.buffer import Buffer
from nnpolicy.policies.config import POLICY_KINDS, NNConfig
from nnpolicy.validation import COUNT, POSITIVE, Field, check_fields

if TYPE_CHECKING:
    from nnpolicy.policies.base import NNPolicy

FORMAT = "nnpolicy-policy"
FORMAT_VERSION = 3
READABLE_VERSIONS = (1, 2, 3)
META_FILE = "policy.json"
LEGACY_ARRAYS_FILE = "buffer.npz"
"""Format 1 kept the arrays under this one name, replaced in place."""
ARRAY_DTYPES = {
    "observations": np.float64,
    "actions": np.float64,
    "rewards": np.float64,
    "lengths": np.int64,
}
REPLAY_DTYPES = {"replays": np.int64, "replay_successes": np.int64}
"""Per-episode replay counts, saved from format 3 on (earlier files load with zeros)."""
DATA_FILE = re.compile(r"(buffer|index)-[0-9a-f]{16}\.(npz|faiss)")
"""Names of the data files ``policy.json`` may point to (nothing else, no paths)."""

META_FIELDS = {
    "kind": Field("str", choices=POLICY_KINDS),
    "env_id": Field("str"),
    "env_kwargs": Field("dict"),
    "observation_size": POSITIVE,
    "action_size": POSITIVE,
    "config": Field("dict"),
    "iterations_done": COUNT,
    "env_steps": Field("int", minimum=0, maximum=10**18),
    "eval_env_steps": Field("int", minimum=0, maximum=10**18, optional=True),
    "buffer_sha256": Field("str"),
    "step_index_state": Field("dict", optional=True),
    "admission_threshold": Field("float", optional=True),
    "archive": Field("dict", optional=True),
}
INDEX_FIELDS = {
    "backend": Field("str", choices=("exact", *APPROXIMATE)),
    "file": Field("str", optional=True),
    "sha256": Field("str", optional=True),
    "trained_at": Field("int", minimum=1, maximum=10**12, optional=True),
    "removed_since_training": Field("int", minimum=0, maximum=10**12, optional=True),
    "removed": Field("int", minimum=0, maximum=10**15, optional=True),
    "next_id": Field("int", minimum=0, maximum=10**15, optional=True),
    "recall": Field("float", minimum=0.0, maximum=1.0, optional=True),
    "replaced_ivf_recall": Field("float", minimum=0.0, maximum=1.0, optional=True),
    "signature": Field("str", optional=True),
}
OPTIONAL_NUMBERS = ("recall", "replaced_ivf_recall")
"""What an approximate index's state may lack: the second is there only once ``--index auto``
replaced its inverted file by the graph."""


def sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _write_data_file(folder: Path, stem: str, suffix: str, write: Any) -> tuple[str, str]:
    """Write a data file under a name made from its checksum; returns (name, sha256).

    ``write`` fills an open binary file. A name that depends on the content is never
    overwritten with other bytes, so the ``policy.json`` in place always finds its files.
    """
    partial = partial_name(folder / f"{stem}{suffix}")
    with partial.open("wb") as handle:
        write(handle)
        handle.flush()
        os.fsync(handle.fileno())
    digest = sha256(partial)
    name = f"{stem}-{digest[:16]}{suffix}"
    replace(partial, folder / name)
    return name, digest


def save_policy(policy: NNPolicy, folder: Path) -> Path:
    """Write ``policy`` into ``folder`` (created if needed); returns the folder.

    The data files are written first under new names, then ``policy.json`` is replaced in one
    rename, then the files it no longer names are removed: a crash at any point leaves the
    folder holding either the previous policy or this one, whole.
    """
    from nnpolicy import __version__

    folder.mkdir(parents=True, exist_ok=True)
    remove_partials(folder)
    arrays = policy.buffer.state()
    buffer_file, buffer_sha = _write_data_file(
        folder,
        "buffer",
        ".npz",
        lambda handle: np.savez(handle, **arrays),  # type: ignore[arg-type]
    )
    index = _index_record(folder, policy.index)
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
        "eval_env_steps": policy.eval_env_steps,
        "admission_threshold": policy.admission_threshold,
        "buffer_file": buffer_file,
        "buffer_sha256": buffer_sha,
        "index": policy.index.describe(),
        "index_state": index,
    }
    if policy.step_index is not None:  # NN-1 with replan_drift: the index of every step
        meta["step_index_state"] = _index_record(folder, policy.step_index)
    if policy.archive is not None:
        meta["archive"] = policy.archive.state()
    write_json_atomic(folder / META_FILE, meta)
    remove_unreferenced(folder, meta)
    return folder


def _index_record(folder: Path, index: Any) -> dict[str, Any]:
    """An index's saved numbers, with the name and checksum of its data file if it has one."""
    numbers, blob = index_state(index)
    record = {**numbers}
    if blob is not None:
        record["file"], record["sha256"] = _write_data_file(
            folder, "index", ".faiss", lambda handle: handle.write(blob)
        )
        record["signature"] = trust.sign(blob)
    return record


def remove_unreferenced(folder: Path, meta: dict[str, Any]) -> None:
    """Remove the data files and partial writes of ``folder`` that ``meta`` does not name."""
    keep = {arrays_file(meta), meta.get("index_state", {}).get("file")}
    keep.add((meta.get("step_index_state") or {}).get("file"))
    remove_partials(folder)
    for old in [
        *folder.glob("buffer-*.npz"),
        *folder.glob("index-*.faiss"),
        *folder.glob(LEGACY_ARRAYS_FILE),
    ]:
        if old.name not in keep:
            remove(old)


def saved_iterations(folder: Path) -> int | None:
    """The iterations the policy saved in ``folder`` had done; None when it holds no policy.

    What a run folder asks of its checkpoint: its ``policy.json`` is read and checked whole.
    """
    if not (folder / META_FILE).is_file():
        return None
    return int(read_meta(folder)["iterations_done"])


def tidy(folder: Path) -> None:
    """Remove what a stopped save left in ``folder``: files its ``policy.json`` does not name."""
    remove_unreferenced(folder, read_meta(folder))


def index_state(index: Any) -> tuple[dict[str, Any], bytes | None]:
    """An index's saved state: exact indexes are rebuilt from the buffer, so need none."""
    state = getattr(index, "state", None)
    return state() if state is not None else ({"backend": "exact"}, None)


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
    if meta.get("format_version") not in READABLE_VERSIONS:
        raise NNPolicyError(
            f"{meta_path} has format version {meta.get('format_version')!r}; this nnpolicy "
            f"reads versions {', '.join(map(str, READABLE_VERSIONS))}"
        )
    fields = dict(META_FIELDS)
    if meta["format_version"] >= 2:  # 3 adds arrays only
        fields["buffer_file"] = Field("str")
        fields["index_state"] = Field("dict")
    check_fields(meta, fields, str(meta_path))
    if not re.fullmatch(r"[0-9a-f]{64}", meta["buffer_sha256"]):
        raise NNPolicyError(f"{meta_path}: buffer_sha256 must be 64 hex digits")
    if meta["format_version"] >= 2:
        if not DATA_FILE.fullmatch(meta["buffer_file"]):
            raise NNPolicyError(f"{meta_path}: buffer_file {meta['buffer_file']!r} is not a name")
        _check_index_state(meta["index_state"], meta_path)
    if meta.get("step_index_state") is not None:
        _check_index_state(meta["step_index_state"], meta_path)
    return meta


def _check_index_state(index: dict[str, Any], meta_path: Path) -> None:
    check_fields(index, INDEX_FIELDS, f"{meta_path}, index_state")
    if index["backend"] in APPROXIMATE:
        missing = [k for k in INDEX_FIELDS if k not in OPTIONAL_NUMBERS and index.get(k) is None]
        if missing:
            raise NNPolicyError(f"{meta_path}, index_state lacks {', '.join(missing)}")
        if not DATA_FILE.fullmatch(index["file"]) or not re.fullmatch(
            r"[0-9a-f]{64}", index["sha256"]
        ):
            raise NNPolicyError(f"{meta_path}, index_state names no valid index file")
        if index["removed"] > index["next_id"]:
            raise NNPolicyError(f"{meta_path}, index_state: removed exceeds next_id")


def arrays_file(meta: dict[str, Any]) -> str:
    """The name of the arrays file that ``meta`` points to."""
    return meta["buffer_file"] if meta["format_version"] >= 2 else LEGACY_ARRAYS_FILE


def read_arrays(folder: Path, meta: dict[str, Any]) -> dict[str, np.ndarray]:
    """The checked arrays of the data file that ``policy.json`` names."""
    path = folder / arrays_file(meta)
    if not path.is_file():
        raise NNPolicyError(f"{folder} holds no {path.name}, which {META_FILE} names")
    if sha256(path) != meta["buffer_sha256"]:
        raise NNPolicyError(
            f"{path} does not match the checksum in {META_FILE}: it was changed or damaged"
        )
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as error:
        raise NNPolicyError(f"cannot read {path} as plain arrays ({error})") from None
    dtypes = {**ARRAY_DTYPES, **(REPLAY_DTYPES if meta["format_version"] >= 3 else {})}
    if set(arrays) != set(dtypes):
        raise NNPolicyError(f"{path} holds arrays {sorted(arrays)}, expected {sorted(dtypes)}")
    for name, dtype in dtypes.items():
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
    if "replays" in arrays:
        _check_replays(arrays, path)
    return arrays


def _check_replays(arrays: dict[str, np.ndarray], path: Path) -> None:
    """One count of replays and of successes per episode, 0 <= successes <= replays."""
    episodes = arrays["lengths"].shape
    replays, successes = arrays["replays"], arrays["replay_successes"]
    for name in REPLAY_DTYPES:
        if arrays[name].shape != episodes:
            raise NNPolicyError(
                f"{path}: {name} has shape {arrays[name].shape}, expected {episodes}"
            )
    if np.any(successes < 0) or np.any(successes > replays):
        raise NNPolicyError(
            f"{path}: replay_successes must lie between 0 and replays for every episode"
        )


def load_policy(
    folder: Path, classes: Mapping[str, type[NNPolicy]], env_id: str | None = None
) -> NNPolicy:
    """Load and check a saved policy; ``env_id`` overrides the environment it was saved with.

    ``classes``: the policy class of each kind (``NNPolicy.load`` passes them), so that saving
    and loading plain data knows nothing of the policies themselves.
    """
    meta = read_meta(folder)
    arrays = read_arrays(folder, meta)
    if meta["kind"] not in classes:
        raise NNPolicyError(f"{folder}: unknown policy kind {meta['kind']!r}")
    config = NNConfig.from_dict(meta["config"])
    chosen = env_id or meta["env_id"]
    policy = classes[meta["kind"]](chosen, config, env_kwargs=meta["env_kwargs"])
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
    # saved before the bar could rise (threshold_rule): tau
    bar = meta.get("admission_threshold")
    policy.admission_threshold = config.threshold if bar is None else float(bar)
    if policy.admission_threshold < config.threshold or (
        config.admitting.rule == "fixed" and policy.admission_threshold != config.threshold
    ):
        raise NNPolicyError(
            f"{folder}: admission_threshold {bar!r} does not fit threshold {config.threshold!r} "
            f"under threshold_rule {config.admitting.rule}"
        )
    saved_archive = meta.get("archive")
    if saved_archive is not None:
        if policy.archive is None:
            raise NNPolicyError(f"{folder}: {META_FILE} holds an archive but archive_size is 0")
        policy.archive.restore(
            saved_archive, policy.observation_size, policy.action_size, str(folder / META_FILE)
        )
    saved_index = meta.get("index_state", {"backend": "exact"})
    restored = saved_index["backend"] in APPROXIMATE and _restore_index(policy, folder, saved_index)
    if restored:
        policy.rebuild_step_index()
    else:
        policy.rebuild_index()
    policy.index_provenance = "restored" if restored else "rebuilt"
    _restore_step_index(policy, folder, meta.get("step_index_state"))
    policy.iterations_done = int(meta["iterations_done"])
    policy.env_steps = int(meta["env_steps"])
    # saved before evaluation steps were counted apart (env_steps then held both): 0
    policy.eval_env_steps = int(meta.get("eval_env_steps") or 0)
    return policy


def _restore_step_index(policy: NNPolicy, folder: Path, saved: dict[str, Any] | None) -> None:
    """Take up a saved approximate index of every step (NN-1 with replan_drift), if one was saved.

    An exact one was rebuilt from the buffer with the main index. A saved one without
    replan_drift in the config, or the other way round with an approximate one, is refused.
    """
    if saved is None:
        if policy.step_index is not None and len(policy.step_index) > 0:
            if policy.step_index.describe()["backend"] != "exact":
                raise NNPolicyError(
                    f"{folder}: {META_FILE} holds no step_index_state, which replan_drift needs"
                )
        return
    if policy.step_index is None:
        raise NNPolicyError(
            f"{folder}: {META_FILE} holds a step_index_state but the config has no replan_drift"
        )
    if saved["backend"] in APPROXIMATE:
        if not _restore_index(policy, folder, saved, policy.step_index, policy.step_keys(0)):
            policy.rebuild_step_index()


def _restore_index(
    policy: NNPolicy,
    folder: Path,
    saved: dict[str, Any],
    target: Any = None,
    keys: np.ndarray | None = None,
) -> bool:
    """Take up the saved approximate index, so that the loaded policy searches as the saved one.

    Only an index this installation signed is handed to faiss's reader (``nnpolicy.trust``);
    for any other this returns False and the caller rebuilds the index from the buffer's keys.
    ``target`` and ``keys``: another index of the policy and its keys (default: the index of
    its retrieval keys).
    """
    path = folder / saved["file"]
    if not path.is_file():
        raise NNPolicyError(f"{folder} holds no {saved['file']}, which {META_FILE} names")
    if sha256(path) != saved["sha256"]:
        raise NNPolicyError(
            f"{path} does not match the checksum in {META_FILE}: it was changed or damaged"
        )
    restore = getattr(policy.index if target is None else target, "restore", None)
    if restore is None:
        raise NNPolicyError(
            f"{folder} was saved with an approximate index but its config asks for "
            f"index {policy.config.engine.index!r}"
        )
    data = path.read_bytes()
    if not trust.signed_here(data, saved.get("signature")):
        return False
    try:
        restore(saved, data, policy.index_keys(0) if keys is None else keys)
    except (ValueError, RuntimeError) as error:
        raise NNPolicyError(f"{path} cannot be used: {error}") from None
    return True
