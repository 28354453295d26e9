"""Watching a policy: its filmed frames (``nnpolicy.experiments.filming``) written as a video or
a strip of stills.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from nnpolicy.errors import NNPolicyError


def write_video(frames: list[np.ndarray], path: Path, fps: int = 30) -> Path:
    """Write ``frames`` as an mp4 (needs imageio-ffmpeg) or a GIF, by ``path``'s suffix."""
    try:
        import imageio.v3 as iio
    except ImportError:
        raise NNPolicyError("videos need imageio: pip install 'nnpolicy[video]'") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        iio.imwrite(path, np.stack(frames), duration=1000 / fps, loop=0)
    elif suffix == ".mp4":
        try:
            iio.imwrite(path, np.stack(frames), fps=fps, codec="libx264", macro_block_size=8)
        except (ImportError, OSError, RuntimeError) as error:
            raise NNPolicyError(
                f"cannot write mp4 ({error}); pip install 'nnpolicy[video]', or write a .gif"
            ) from None
    else:
        raise NNPolicyError(f"video file must end in .mp4 or .gif, got {path.name}")
    return path


def write_strip(frames: list[np.ndarray], path: Path, title: str, count: int = 6) -> Path:
    """A row of ``count`` evenly spaced frames, as a PNG."""
    picks = np.linspace(0, len(frames) - 1, count).round().astype(int)
    figure = Figure(figsize=(1.8 * count, 2.1))
    axes = figure.subplots(1, count)
    for axis, pick in zip(np.atleast_1d(axes), picks, strict=True):
        axis.imshow(frames[pick])
        axis.set_title(f"step {pick}", fontsize=7)
        axis.axis("off")
    figure.suptitle(title, fontsize=9)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=90)
    return path


def check_video(out: Path, fps: int) -> None:
    """Refuse a video file or a frame rate that ``write_video`` could not write, before filming."""
    from nnpolicy.validation import Field, check_value

    check_value(fps, Field("int", minimum=1, maximum=1000), "--fps")
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise NNPolicyError(f"--out must end in .mp4 or .gif, got {str(out)!r}")
