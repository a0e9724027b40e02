"""The input's placement on the device clock: noise does not move it, lost frames are found."""

from __future__ import annotations

import numpy as np

from audioserver.devices.input_place import InputPlacement

RATE = 8000
BLOCK = 80  # 10 ms
MS = 1_000_000


def _feed(
    place: InputPlacement, blocks: int, *, lost_at: int | None = None, lost: int = 0, late=None
):
    """Blocks of BLOCK frames read every 10 ms from an input whose frame captured at device
    time 1000 + k holds the value k (``lost`` frames captured before block ``lost_at`` never
    reach the reader); ``late(i)``: frames a reading's clock is late by.  Returns every
    (device time, frames) placed and the jumps."""
    placed, jumps, captured = [], [], 0
    for i in range(blocks):
        if i == lost_at:
            captured += lost
        frames = np.arange(captured, captured + BLOCK, dtype=np.float32)
        captured += BLOCK
        last_time = 1000 + captured - 1
        out, jump = place.place(frames, i * 10 * MS, last_time + (late(i) if late else 0))
        placed += out
        if jump:
            jumps.append(jump)
    return placed, jumps


def _times(placed):
    """Device time of every frame placed, and the frame's capture index."""
    times = np.concatenate([t + np.arange(len(b)) for t, b in placed])
    return times, np.concatenate([b for _, b in placed])


def test_a_steady_input_is_placed_at_its_capture_times():
    place = InputPlacement(RATE)
    placed, jumps = _feed(place, 50)
    times, frames = _times(placed)
    assert jumps == [] and place.reanchors == 0
    assert np.array_equal(times, 1000 + frames)


def test_late_readings_alone_do_not_move_it():
    place = InputPlacement(RATE)
    # a busy host: every third reading sees the clock 5 ms late, one stall of 30 ms
    placed, jumps = _feed(place, 60, late=lambda i: 240 if i == 30 else 40 * (i % 3 == 1))
    times, frames = _times(placed)
    assert jumps == [] and place.gaps == 0
    assert np.array_equal(times, 1000 + frames) and len(frames) == 60 * BLOCK  # none held back


def test_frames_lost_without_a_flag_are_found_and_what_follows_is_placed_right():
    place = InputPlacement(RATE)
    placed, jumps = _feed(place, 60, lost_at=20, lost=160)  # 20 ms lost before block 20
    times, frames = _times(placed)
    assert place.gaps == 1 and place.frames_lost == 160 and jumps == [160]
    # every frame placed once, in order, at its capture time: the blocks read between the gap
    # and its confirmation were held, not placed early
    assert np.all(np.diff(times) > 0) and len(frames) == 60 * BLOCK
    assert np.array_equal(times, 1000 + frames)


def test_a_loss_is_found_under_noisy_readings_too():
    place = InputPlacement(RATE)
    rng = np.random.default_rng(1)
    # a loaded host: most readings within a few frames, one in three up to 5 ms late
    noise = rng.integers(0, 4, size=80) + (rng.random(80) < 1 / 3) * rng.integers(0, 40, size=80)
    placed, jumps = _feed(place, 80, lost_at=30, lost=400, late=lambda i: int(noise[i]))
    times, frames = _times(placed)
    assert place.gaps == 1 and len(jumps) == 1
    assert abs(jumps[0] - 400) <= 8  # within 1 ms of the 50 ms lost
    assert np.max(np.abs(times - (1000 + frames))) <= 8


def test_an_overflow_re_anchors_at_once():
    place = InputPlacement(RATE)
    _feed(place, 10)
    frames = np.zeros(BLOCK, np.float32)
    out, jump = place.place(frames, 100 * MS, 1000 + 11 * BLOCK - 1 + 400, overflowed=True)
    assert jump == 400 and out[-1][0] == 1000 + 10 * BLOCK + 400


def test_restart_forgets_the_old_stream():
    place = InputPlacement(RATE)
    _feed(place, 10, lost_at=2, lost=80)
    place.restart()
    assert place.offset is None and place.gaps == 0
    placed, _ = _feed(place, 5)
    assert placed[0][0] == 1000


def test_readings_scattered_both_ways_by_a_fragment_are_not_gaps():
    place = InputPlacement(RATE)
    rng = np.random.default_rng(2)
    # a loaded sound server: readings off by a 20 ms fragment either way, in short runs
    scatter = np.repeat(rng.choice([-160, 0, 160], size=40), 3)
    _, _ = _feed(place, 120, late=lambda i: int(scatter[i]))
    assert place.gaps == 0


def test_one_early_reading_does_not_hold_the_offset_down():
    place = InputPlacement(RATE)
    # a fragment counted early once: one reading 20 ms early, then steady readings
    placed, jumps = _feed(place, 300, late=lambda i: -160 if i == 20 else 0)
    assert place.offset == 1000 and jumps == [-160, 160]
    times, frames = _times(placed[80:])  # once the early reading has left the 0.5 s window
    assert np.array_equal(times, 1000 + frames)


def test_a_loss_soon_after_a_stall_is_found():
    place = InputPlacement(RATE)
    # a 30 ms stall, then 25 ms of frames lost 50 ms later
    placed, _ = _feed(place, 200, lost_at=35, lost=200, late=lambda i: 240 if i == 30 else 0)
    assert place.offset == 1200
    times, frames = _times(placed[-40:])
    assert np.array_equal(times, 1000 + frames)


def test_an_overflow_counts_the_frames_it_lost():
    place = InputPlacement(RATE)
    _feed(place, 10)
    place.place(np.zeros(BLOCK, np.float32), 100 * MS, 1000 + 11 * BLOCK - 1 + 400, overflowed=True)
    assert place.gaps == 1 and place.frames_lost == 400
