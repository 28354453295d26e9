"""TensorBoard logs of a run's metrics, written with tensorboardX (``nnpolicy[tensorboard]``).

Every metrics row (``METRIC_COLUMNS``: one per iteration) becomes one scalar per column, under
the column's name, at step = the row's ``iteration``; the event's wall time is when it was
written. tensorboardX needs numpy and protobuf only, so the extra brings in no torch and no
TensorFlow. ``read_scalars`` reads event files back (TensorBoard's record format, each record's
checksums checked) without TensorBoard itself.
"""

from __future__ import annotations

import math
import os
import struct
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from nnpolicy.errors import NNPolicyError

INSTALL = "pip install 'nnpolicy[tensorboard]'"
STEP = "iteration"
"""The column that gives each row's step."""
EVENTS_GLOB = "events.out.tfevents.*"


def _tensorboardx() -> Any:
    try:
        import tensorboardX
    except ImportError:
        raise NNPolicyError(f"TensorBoard logs need tensorboardX: {INSTALL}") from None
    return tensorboardX


def require() -> None:
    """Refuse at once, in one line, when the extra is missing (before any work is done)."""
    _tensorboardx()


class ScalarLog:
    """An open TensorBoard log in ``logdir``: ``write`` one metrics row at a time.

    Each row is flushed to disk as it is written. A log opened again on the same folder adds an
    events file beside the earlier ones, which TensorBoard reads as one run.
    """

    def __init__(self, logdir: str | Path):
        if str(logdir).strip() == "":
            raise NNPolicyError("the TensorBoard folder is empty; name a folder, e.g. tb/reacher")
        self.logdir = Path(logdir)
        for parent in [self.logdir, *self.logdir.parents]:
            if parent.exists() and not parent.is_dir():
                raise NNPolicyError(f"{parent} is a file, so {logdir} cannot hold TensorBoard logs")
        writer_class = _tensorboardx().SummaryWriter
        self.logdir.mkdir(parents=True, exist_ok=True)
        # tensorboardX names a file by the second it opened it: the suffix keeps a log opened
        # again within the same second from replacing the earlier file
        suffix = f".{time.time_ns()}.{os.getpid()}"
        self._writer = writer_class(
            logdir=str(self.logdir), flush_secs=3600, filename_suffix=suffix
        )

    def write(self, row: Mapping[str, float]) -> None:
        """One scalar per column of ``row``, at step ``row["iteration"]``, flushed."""
        step = int(row[STEP])
        for name, value in row.items():
            self._writer.add_scalar(name, float(value), step)
        self._writer.flush()

    def write_rows(self, rows: Iterable[Mapping[str, float]]) -> None:
        """``write`` each of ``rows``."""
        for row in rows:
            self.write(row)

    def close(self) -> None:
        """Flush and close the events file."""
        self._writer.close()

    def __enter__(self) -> ScalarLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def clear(logdir: Path) -> None:
    """Remove the events files of ``logdir`` (before a log is written again from scratch)."""
    for events in logdir.glob(EVENTS_GLOB):
        events.unlink()


def read_scalars(logdir: str | Path) -> dict[str, list[tuple[int, float]]]:
    """Every scalar of the events files in ``logdir``: tag -> [(step, value), ...], in order.

    Files are read in name order (their names start with the time they were opened); a record
    whose checksum fails is refused.
    """
    _tensorboardx()
    from tensorboardX.proto.event_pb2 import Event
    from tensorboardX.record_writer import masked_crc32c

    scalars: dict[str, list[tuple[int, float]]] = {}
    for path in sorted(Path(logdir).glob(EVENTS_GLOB)):
        data = path.read_bytes()
        at = 0
        while at + 12 <= len(data):
            header = data[at : at + 8]
            (length,) = struct.unpack("Q", header)
            (header_crc,) = struct.unpack("I", data[at + 8 : at + 12])
            body = data[at + 12 : at + 12 + length]
            end = at + 12 + length + 4
            if header_crc != masked_crc32c(header) or end > len(data):
                raise NNPolicyError(f"{path} is damaged at byte {at}")
            (body_crc,) = struct.unpack("I", data[end - 4 : end])
            if body_crc != masked_crc32c(body):
                raise NNPolicyError(f"{path} is damaged at byte {at}")
            event = Event.FromString(body)
            for value in event.summary.value:
                if value.HasField("simple_value"):
                    scalars.setdefault(value.tag, []).append((event.step, value.simple_value))
            at = end
    return scalars


def same_value(logged: float, value: float) -> bool:
    """Whether a logged scalar (float32, as TensorBoard keeps them) is ``value``."""
    if math.isnan(value):
        return math.isnan(logged)
    return logged == float(struct.unpack("f", struct.pack("f", value))[0])


__all__ = ["INSTALL", "ScalarLog", "clear", "read_scalars", "require", "same_value"]
