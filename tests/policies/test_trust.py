"""Saved indexes from elsewhere never reach faiss's reader: only this installation's signed ones."""

import json

import faiss
import numpy as np
import pytest

from nnpolicy import trust
from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NN2, NNConfig, NNPolicy
from nnpolicy.policies.storage import sha256

POINT = "nnpolicy/PointMass-v0"


@pytest.fixture(autouse=True)
def own_key(tmp_path, monkeypatch):
    monkeypatch.setenv("NNPOLICY_KEY_FILE", str(tmp_path / "keys" / "signing.key"))


@pytest.fixture
def saved(tmp_path):
    config = NNConfig(train_episodes=20, eval_episodes=0, seed=1).with_options(index="ivf")
    policy = NN2(POINT, config).learn(2)
    policy.save(tmp_path / "p")
    return policy, tmp_path / "p"


def queries(policy):
    return np.random.default_rng(0).uniform(-1, 1, (50, policy.key_size))


def forbid_faiss_reader(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("faiss's reader was handed bytes this installation did not sign")

    monkeypatch.setattr(faiss, "deserialize_index", refuse)


def forge(folder, data):
    """Put ``data`` in place of the saved index, naming and checksumming it as a forger would."""
    meta_path = folder / "policy.json"
    meta = json.loads(meta_path.read_text())
    path = folder / meta["index_state"]["file"]
    path.write_bytes(data)
    meta["index_state"]["sha256"] = sha256(path)
    meta_path.write_text(json.dumps(meta))


def test_an_index_this_installation_saved_is_taken_up_as_it_was(saved):
    policy, folder = saved
    loaded = NNPolicy.load(folder)
    assert loaded.index_provenance == "restored"
    assert policy.index.describe()["backend"] == "ivf-sqfp16"
    np.testing.assert_array_equal(
        loaded.search(queries(loaded))[1], policy.search(queries(policy))[1]
    )


@pytest.mark.parametrize(
    "damage",
    [
        lambda data: data[: len(data) // 2],  # truncated
        lambda data: data[:16] + np.random.default_rng(0).bytes(len(data) - 16),  # random body
        lambda data: bytes(b ^ 0xFF for b in data[:8]) + data[8:],  # header flipped
        lambda data: data,  # the same bytes, but a signature the forger could not make
    ],
)
def test_a_forged_index_is_rebuilt_from_the_keys_never_read(saved, monkeypatch, damage):
    policy, folder = saved
    meta = json.loads((folder / "policy.json").read_text())
    original = (folder / meta["index_state"]["file"]).read_bytes()
    forge(folder, damage(original))
    meta = json.loads((folder / "policy.json").read_text())
    meta["index_state"]["signature"] = "0" * 64
    (folder / "policy.json").write_text(json.dumps(meta))
    forbid_faiss_reader(monkeypatch)
    loaded = NNPolicy.load(folder)
    assert loaded.index_provenance == "rebuilt"
    reference = NN2(POINT, policy.config)
    reference.buffer = policy.buffer
    reference.rebuild_index()  # what any installation makes of the buffer's keys
    np.testing.assert_array_equal(
        loaded.search(queries(loaded))[1], reference.search(queries(reference))[1]
    )


def test_a_folder_signed_with_another_installation_s_key_is_rebuilt(saved, tmp_path, monkeypatch):
    _, folder = saved
    monkeypatch.setenv("NNPOLICY_KEY_FILE", str(tmp_path / "elsewhere" / "signing.key"))
    forbid_faiss_reader(monkeypatch)
    assert NNPolicy.load(folder).index_provenance == "rebuilt"


def test_the_key_lives_outside_every_folder_and_a_damaged_key_is_one_line(saved, tmp_path):
    _, folder = saved
    key = trust.key_path()
    assert key.is_file() and len(key.read_bytes()) == trust.KEY_BYTES
    assert oct(key.stat().st_mode & 0o777) == "0o600"
    assert all(key.read_bytes() not in path.read_bytes() for path in folder.iterdir())
    key.write_bytes(b"short")
    with pytest.raises(NNPolicyError, match="not a 32-byte signing key") as caught:
        NNPolicy.load(folder)
    assert "\n" not in str(caught.value)
