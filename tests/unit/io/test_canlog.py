"""The run's CAN log (hil/io/record/canlog.py) against python-can's own writer: the same file to the byte."""

from __future__ import annotations

import random
from pathlib import Path

import can
import pytest

from hil.io.record.canlog import CanLog


def frames(n: int, seed: int = 7) -> list[can.Message]:
    """A bench's traffic and then some: rx and tx, short and long frames, standard and extended ids, the
    channels interfaces give (none, a name, a number), a frame whose data is longer than its dlc, and
    now and then an error, a remote and an FD frame, which the fast path must hand to python-can in turn."""
    rnd = random.Random(seed)
    t = 1_734_500_000.123456  # an epoch time, as a realtime run's frames have
    out = []
    for _ in range(n):
        t += rnd.choice((0.0, 50e-6, 1e-3, 0.0123456789))
        kind = rnd.random()
        channel = rnd.choice((None, None, "vcan0", "can1", 2, "239.74.163.9"))
        if kind < 0.01:
            out.append(can.Message(timestamp=t, is_error_frame=True, channel=channel, arbitration_id=0x20000080))
        elif kind < 0.02:
            out.append(can.Message(timestamp=t, is_remote_frame=True, arbitration_id=0x123, dlc=4, channel=channel))
        elif kind < 0.03:
            out.append(
                can.Message(timestamp=t, is_fd=True, arbitration_id=0x321, data=bytes(range(20)), channel=channel)
            )
        else:
            ext = rnd.random() < 0.2
            data = bytes(rnd.randrange(256) for _ in range(rnd.randrange(9)))
            out.append(
                can.Message(
                    timestamp=t,
                    arbitration_id=rnd.randrange(1 << 29) if ext else rnd.randrange(1 << 11),
                    is_extended_id=ext,
                    data=data,
                    is_rx=rnd.random() < 0.5,
                    channel=channel,
                )
            )
    return out


def reference(path: Path, msgs: list[can.Message]) -> bytes:
    with can.Logger(str(path)) as w:
        for m in msgs:
            w.on_message_received(m)
    return path.read_bytes()


def ours(path: Path, msgs: list[can.Message], batch: int) -> bytes:
    log = CanLog(path)
    for k in range(0, len(msgs), batch):
        log.write(msgs[k : k + batch])
    log.stop()
    return path.read_bytes()


@pytest.mark.parametrize("batch", [1, 64, 5000])
def test_a_blf_log_is_python_cans_to_the_byte(tmp_path: Path, batch: int) -> None:
    msgs = frames(12_000)  # 12 000 objects of 48 bytes: more than four of BLFWriter's 128 KiB containers
    want = reference(tmp_path / "ref.blf", msgs)
    got = ours(tmp_path / "ours.blf", msgs, batch)
    assert len(got) == len(want) and got == want
    back = list(can.BLFReader(str(tmp_path / "ours.blf")))  # and python-can reads it back
    assert len(back) == len(msgs)
    plain = [(b, m) for b, m in zip(back, msgs) if not (m.is_error_frame or m.is_remote_frame or m.is_fd)]
    assert all(b.arbitration_id == m.arbitration_id and b.data == m.data and b.is_rx == m.is_rx for b, m in plain)


def test_a_frame_before_the_log_start_is_stamped_zero_as_python_can_does(tmp_path: Path) -> None:
    # a held frame handed over late carries an older stamp than the first one logged
    msgs = [can.Message(timestamp=100.0, arbitration_id=1, data=b"\1"), can.Message(timestamp=99.5, arbitration_id=2)]
    assert ours(tmp_path / "o.blf", msgs, 2) == reference(tmp_path / "r.blf", msgs)


def test_a_candump_log_goes_through_python_can(tmp_path: Path) -> None:
    msgs = [m for m in frames(300) if not m.is_fd]
    assert ours(tmp_path / "o.log", msgs, 64) == reference(tmp_path / "r.log", msgs)
