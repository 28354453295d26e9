import gymnasium as gym
import numpy as np
import pytest

from nnpolicy.experiments.filming import follow_body


def cheetah_share(frame):
    """Share of the frame's pixels in the cheetah's tan and pink (not floor, sky or shadow)."""
    f = frame.astype(int)
    red, green, blue = f[..., 0], f[..., 1], f[..., 2]
    return float(np.mean((red - blue > 60) & (red > green)))


def frame_far_ahead(env, x=20.0):
    """The frame with the cheetah moved to ``x``, after a first frame where it started."""
    env.reset(seed=0)
    env.render()  # a free camera is placed where the body is at the first frame
    base = env.unwrapped
    qpos = base.data.qpos.copy()
    qpos[0] = x
    base.set_state(qpos, base.data.qvel.copy())
    return env.render()


@pytest.mark.parametrize(
    "env_id", ["nnpolicy/SparseHalfCheetah-v0", "nnpolicy/DenseHalfCheetah-v0"]
)
def test_the_half_cheetah_camera_follows_the_cheetah(env_id):
    env = gym.make(env_id, render_mode="rgb_array", width=120, height=120)
    assert cheetah_share(frame_far_ahead(env)) > 0.005
    env.close()


def test_a_camera_the_user_names_is_kept():
    env = gym.make(
        "nnpolicy/SparseHalfCheetah-v0",
        render_mode="rgb_array",
        width=120,
        height=120,
        camera_id=-1,
    )
    follow_body(env)
    assert cheetah_share(frame_far_ahead(env)) == 0.0  # the free camera stayed at the start
    env.close()


def test_frames_of_any_mujoco_body_follow_it():
    env = gym.make("HalfCheetah-v5", render_mode="rgb_array", width=120, height=120)
    assert cheetah_share(frame_far_ahead(env)) == 0.0  # Gymnasium's own free camera
    follow_body(env)
    assert cheetah_share(frame_far_ahead(env)) > 0.005
    env.close()
    reacher = gym.make("Reacher-v5", render_mode="rgb_array", width=64, height=64)
    follow_body(reacher)  # no tracking camera in its model: left as it is
    assert reacher.unwrapped.mujoco_renderer.camera_id == -1
    reacher.close()
