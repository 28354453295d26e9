"""Return-then-explore while the buffer is empty: the novelty archive."""

import json

import numpy as np
import pytest

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies import NN1, NN2, NNConfig, NNPolicy
from nnpolicy.policies.archive import NoveltyArchive, return_draw
from nnpolicy.policies.protocol import evaluation_episodes
from nnpolicy.rollout.episodes import TRAIN, Episode

CAR = "nnpolicy/SparseMountainCar-v0"


def episode(cells: list[int]) -> Episode:
    """A 1-D episode whose observations sit in the given cells (of width 1)."""
    observations = np.array(cells, dtype=np.float64)[:, None] + 0.5
    actions = np.arange(len(cells), dtype=np.float64)[:, None] / 10
    return Episode(observations, actions, np.zeros(len(cells)), False)


def novelty(cells: list[int], counts: dict[int, int]) -> float:
    return max(1 / np.sqrt(counts[c]) for c in cells)


def test_the_archive_keeps_the_most_novel_episodes():
    rng = np.random.default_rng(0)
    archive = NoveltyArchive(3, np.array([1.0]))
    counts: dict[int, int] = {}  # episodes that visited each cell
    kept: list[tuple[int, list[int]]] = []  # (age, cells), the rule written out
    age = 0
    for _ in range(6):  # batches of 4 episodes wandering over 12 cells
        batch = [rng.integers(0, 12, size=rng.integers(1, 8)).tolist() for _ in range(4)]
        archive.offer([episode(cells) for cells in batch])
        for cells in batch:
            for cell in set(cells):
                counts[cell] = counts.get(cell, 0) + 1
        candidates = kept + [(age + i, cells) for i, cells in enumerate(batch)]
        age += len(batch)
        candidates.sort(key=lambda c: (-novelty(c[1], counts), -c[0]))
        kept = candidates[:3]
        assert archive.ages == [a for a, _ in kept]
        for actions, (_, cells) in zip(archive.actions, kept, strict=True):
            np.testing.assert_array_equal(actions, episode(cells).actions)
        # no episode left out is more novel than one kept
        worst = min(novelty(cells, counts) for _, cells in kept)
        assert all(novelty(cells, counts) <= worst for _, cells in candidates[3:])
    assert archive.offered == 24
    assert archive.counts == {(cell,): n for cell, n in counts.items()}


def test_a_lone_visit_makes_an_episode_most_novel_and_its_prefix_ends_there():
    archive = NoveltyArchive(1, np.array([1.0]))
    common = [0, 1, 2, 1, 0]
    archive.offer([episode(common), episode([0, 1, 2, 3, 3, 2]), episode(common)])
    assert archive.ages == [1]  # the only episode that reached cell 3
    assert archive.prefix(0) == 3  # its first step in cell 3
    # once others reach cell 3 too, the first of them no longer stands out; the newest stays
    archive.offer([episode([0, 3]), episode([0, 3, 4])])
    assert archive.ages == [4] and archive.prefix(0) == 2


def test_returning_rows_replay_the_nearest_archived_prefix():
    archive = NoveltyArchive(2, np.array([1.0]))
    archive.offer([episode([0, 1, 5]), episode([3, 4, 4, 9])])
    first = np.array([[3.2], [0.1], [2.9]])
    actions = np.full((3, 6, 1), -1.0)
    returned = archive.returned(first, actions, np.array([True, True, False]))
    index_of_3 = archive.ages.index(1)
    assert archive.nearest(first[:1])[0] == index_of_3
    np.testing.assert_array_equal(returned[0, :3, 0], [0.0, 0.1, 0.2])  # to cell 9 at step 3
    np.testing.assert_array_equal(returned[0, 3:, 0], -1.0)
    np.testing.assert_array_equal(returned[1, :2, 0], [0.0, 0.1])  # to cell 5 at step 2
    np.testing.assert_array_equal(returned[2], actions[2])


def car(**settings) -> NNPolicy:
    archive = {"archive_size": 4, "archive_share": 0.6}
    if settings.get("archive_size") == 0:  # no archive: its share would be refused
        archive = {}
    config = dict(
        **archive,
        train_episodes=8,
        eval_episodes=3,
        batch_episodes=4,
        max_episode_steps=60,  # random actions never reach the flag this soon
        seed=2,
    )
    return NN1(CAR, NNConfig().with_options(**{**config, **settings}))


def test_exploring_episodes_return_as_their_own_draw_says():
    policy = car()
    first = policy.run_episodes(4, TRAIN, 0, explore=True)  # the archive is empty: no return
    assert len(policy.archive) == 4 and policy.buffer.episodes == 0
    archived = [a.copy() for a in policy.archive.actions]
    prefixes = [policy.archive.prefix(i) for i in range(4)]
    firsts = np.stack(policy.archive.firsts)
    plain = NN1(CAR, NNConfig(max_episode_steps=60, seed=2, batch_episodes=4))
    uniform = plain.run_episodes(8, TRAIN, 0, explore=True)
    for one, other in zip(first, uniform[:4], strict=True):
        np.testing.assert_array_equal(one.actions, other.actions)
    second = policy.run_episodes(8, TRAIN, 0, explore=True)[4:]  # numbers 4-7, archive full
    returned = 0
    for number, (one, other) in enumerate(zip(second, uniform[4:], strict=True), start=4):
        if return_draw(2, TRAIN, 0, number) < 0.6:
            nearest = int(np.argmin(((firsts - one.observations[0]) ** 2).sum(axis=1)))
            length = prefixes[nearest]
            np.testing.assert_array_equal(one.actions[:length], archived[nearest][:length])
            np.testing.assert_array_equal(one.actions[length:], other.actions[length:])
            returned += length > 0
        else:
            np.testing.assert_array_equal(one.actions, other.actions)
    assert returned >= 1


def test_evaluation_is_unaffected_by_the_archive():
    policy, plain = car(), car(archive_size=0)
    policy.learn(1)
    assert len(policy.archive) > 0 and plain.archive is None
    pairs = zip(evaluation_episodes(policy, 5), evaluation_episodes(plain, 5), strict=True)
    for one, other in pairs:
        np.testing.assert_array_equal(one.actions, other.actions)


@pytest.mark.parametrize("cls", [NN1, NN2])
def test_a_saved_archive_resumes_as_an_uninterrupted_run(tmp_path, cls):
    settings = dict(archive_size=3, archive_share=0.7, train_episodes=8, eval_episodes=2)
    settings.update(batch_episodes=4, max_episode_steps=50, seed=1)
    whole = cls(CAR, NNConfig().with_options(**settings))
    rows = []
    whole.learn(3, callback=rows.append)
    part = cls(CAR, NNConfig().with_options(**settings))
    part.learn(1)
    part.save(tmp_path / "p")
    saved = json.loads((tmp_path / "p" / "policy.json").read_text())
    assert len(saved["archive"]["episodes"]) == 3
    loaded = NNPolicy.load(tmp_path / "p")
    resumed = []
    loaded.learn(2, callback=resumed.append)
    strip = [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows[1:]]
    assert strip == [{k: v for k, v in row.items() if k != "wall_time_s"} for row in resumed]
    assert loaded.archive.state() == whole.archive.state()


def test_a_damaged_archive_is_refused_in_one_line(tmp_path):
    policy = car()
    policy.learn(1)
    policy.save(tmp_path / "p")
    path = tmp_path / "p" / "policy.json"
    meta = json.loads(path.read_text())
    for damage in (
        lambda a: a.update(counts=a["counts"][:-1]),
        lambda a: a["episodes"][0].update(actions=[[float("nan")]] * 3),
        lambda a: a["episodes"][0].update(first=[1.0]),
        lambda a: a.update(episodes=a["episodes"] * 2),
        lambda a: a.pop("offered"),
    ):
        broken = json.loads(json.dumps(meta))
        damage(broken["archive"])
        path.write_text(json.dumps(broken))
        with pytest.raises(NNPolicyError, match="archive") as caught:
            NNPolicy.load(tmp_path / "p")
        assert "\n" not in str(caught.value)
    broken = json.loads(json.dumps(meta))
    broken["config"]["exploration"]["archive"] = None
    path.write_text(json.dumps(broken))
    with pytest.raises(NNPolicyError, match="archive_size is 0"):
        NNPolicy.load(tmp_path / "p")


@pytest.mark.parametrize(
    "settings",
    [{"archive_size": -1}, {"archive_share": 1.5}, {"archive_cell": 0.0}, {"archive_size": 0.5}],
)
def test_bad_archive_settings_are_one_line_errors(settings):
    if "archive_size" not in settings:
        settings = {**settings, "archive_size": 2}
    with pytest.raises(NNPolicyError, match="archive") as caught:
        NNConfig().with_options(**settings)
    assert "\n" not in str(caught.value)


def test_without_an_archive_nothing_is_measured_or_saved(tmp_path):
    policy = car(archive_size=0)
    assert policy.archive is None
    policy.learn(1)
    policy.save(tmp_path / "p")
    assert "archive" not in json.loads((tmp_path / "p" / "policy.json").read_text())


def test_an_archive_setting_without_an_archive_is_refused():
    with pytest.raises(NNPolicyError, match="archive_share applies only with archive_size above 0"):
        NNConfig().with_options(archive_share=0.3)
