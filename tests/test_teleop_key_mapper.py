"""The keyboard teleop's ROS-free core: key -> command, speed steps, hold/release, ranges, key decoding."""

import pytest
from solo12_teleop.command_ranges import (
    TABLE_V_RANGES,
    CommandRanges,
    RangeError,
    load_ranges,
    ranges_from_metadata,
)
from solo12_teleop.key_mapper import BINDINGS, KEY_BINDINGS, KeyTeleop, speed_steps
from solo12_teleop.terminal_keys import KeyDecoder

# The shipped bundles' training ranges (= Table V): vx +-1.0, vy +-0.8 m/s, yaw +-0.65 rad/s, and
# planar commands under 0.2 m/s trained as "stand".
SHIPPED = CommandRanges((-1.0, 1.0), (-0.8, 0.8), (-0.65, 0.65), min_planar_mps=0.2)


def teleop(**kwargs) -> KeyTeleop:
    return KeyTeleop(SHIPPED, **kwargs)


def test_every_motion_at_half_speed():
    t = teleop(latch=True)
    expected = {
        "w": (0.5, 0.0, 0.0),  # 0.5 x 1.0 m/s
        "up": (0.5, 0.0, 0.0),
        "s": (-0.5, 0.0, 0.0),
        "a": (0.0, 0.4, 0.0),  # 0.5 x 0.8 m/s
        "d": (0.0, -0.4, 0.0),
        "j": (0.0, 0.0, 0.325),  # 0.5 x 0.65 rad/s
        "right": (0.0, 0.0, -0.325),
        "u": (0.5, 0.0, 0.325),
        "o": (0.5, 0.0, -0.325),
    }
    for key, command in expected.items():
        assert t.press(key, 0.0) != ""
        assert t.command(0.0) == pytest.approx(command), key


def test_capitals_work_and_unbound_keys_do_nothing():
    t = teleop(latch=True)
    assert t.press("W", 0.0) == "forward" and t.command(0.0) == pytest.approx((0.5, 0.0, 0.0))
    assert t.press("x", 0.1) == "" and t.command(0.1) == pytest.approx((0.5, 0.0, 0.0))


def test_speed_steps_stay_in_the_range_and_above_zero_below():
    # The slowest planar motion is strafing (0.8 m/s at 100 %); 0.2 m/s needs 25 %: steps 30 %..100 %.
    assert speed_steps(SHIPPED) == range(3, 11)
    assert speed_steps(TABLE_V_RANGES) == range(1, 11)  # no zero_below: down to 10 %
    t = teleop(latch=True)
    t.press("w", 0.0)
    for _ in range(8):
        t.press("+", 0.0)
    assert t.speed == 1.0 and t.command(0.0) == pytest.approx((1.0, 0.0, 0.0))  # capped at the range
    for _ in range(10):
        t.press("-", 0.0)
    assert t.speed == 0.3 and t.command(0.0) == pytest.approx((0.3, 0.0, 0.0))
    t.press("a", 0.0)
    assert t.command(0.0)[1] == pytest.approx(0.24)  # 0.3 x 0.8 m/s, still above 0.2 m/s


def test_starting_speed_is_checked():
    assert teleop(speed=0.8).speed == 0.8
    for bad in (0.2, 0.55, 1.1):
        with pytest.raises(ValueError, match="not one of 0.3, 0.4"):
            teleop(speed=bad)


def test_held_key_repeats_and_release_stops():
    t = teleop()  # first repeat may take 0.7 s, later ones 0.25 s apart
    t.press("w", 0.0)
    assert t.command(0.69) == pytest.approx((0.5, 0.0, 0.0))  # waiting for the autorepeat
    t.press("w", 0.5)  # first repeat: now the key must repeat within 0.25 s
    assert t.command(0.74) == pytest.approx((0.5, 0.0, 0.0))
    assert t.command(0.76) == (0.0, 0.0, 0.0)  # no repeat by 0.75 s: let go
    assert t.motion(0.76) is None
    t.press("w", 1.0)  # a new press, not a repeat: 0.7 s again
    assert t.command(1.69) == pytest.approx((0.5, 0.0, 0.0)) and t.command(1.71) == (0.0, 0.0, 0.0)


def test_a_single_tap_moves_for_the_first_repeat_time():
    t = teleop(first_repeat_s=0.4, repeat_gap_s=0.1)
    t.press("j", 10.0)
    assert t.command(10.39)[2] == pytest.approx(0.325) and t.command(10.41) == (0.0, 0.0, 0.0)


def test_another_key_while_holding_switches_at_once():
    t = teleop()
    t.press("w", 0.0)
    t.press("a", 0.1)
    assert t.command(0.2) == pytest.approx((0.0, 0.4, 0.0))


def test_latch_holds_until_space():
    t = teleop(latch=True)
    t.press("w", 0.0)
    assert t.command(1000.0) == pytest.approx((0.5, 0.0, 0.0))
    assert t.press("space", 1000.0) == "stop" and t.command(1000.0) == (0.0, 0.0, 0.0)


def test_space_stops_and_quit_zeroes():
    t = teleop()
    t.press("w", 0.0)
    t.press("space", 0.1)
    assert t.command(0.1) == (0.0, 0.0, 0.0) and not t.quit
    t.press("w", 0.2)
    assert t.press("q", 0.3) == "quit" and t.quit and t.command(0.3) == (0.0, 0.0, 0.0)
    assert teleop().press("ctrl-d", 0.0) == "quit"


def test_every_key_is_bound_once():
    keys = [k for b in BINDINGS for k in b.keys]
    assert len(keys) == len(set(keys)) == len(KEY_BINDINGS)


def test_ranges_from_the_shipped_bundle():
    ranges = load_ranges(None)  # policies/solo12_flat
    assert ranges.axes() == ((-1.0, 1.0), (-0.8, 0.8), (-0.65, 0.65))
    assert ranges.min_planar_mps == 0.2 and ranges.source.endswith("solo12_flat")


def test_ranges_are_clipped_to_table_v_and_checked():
    metadata = {
        "training": {
            "config": {
                "env": {
                    "commands": {"lin_vel_x_mps": [-0.5, 2.0], "yaw_rate_radps": [-0.3, 0.3]},
                }
            }
        }
    }
    ranges = ranges_from_metadata(metadata)
    # vx high 2.0 is clipped to Table V's 1.0; vy (absent) is Table V's; no zero_below -> 0.
    assert ranges.axes() == ((-0.5, 1.0), (-0.8, 0.8), (-0.3, 0.3)) and ranges.min_planar_mps == 0.0
    t = KeyTeleop(ranges, latch=True)
    t.press("s", 0.0)
    assert t.command(0.0) == pytest.approx((-0.25, 0.0, 0.0))  # back: 0.5 x 0.5 m/s
    assert ranges_from_metadata({"training": {}}) == TABLE_V_RANGES  # a bundle made elsewhere
    metadata["training"]["config"]["env"]["commands"]["lin_vel_y_mps"] = [0.2, 0.8]
    with pytest.raises(RangeError, match=r"lin_vel_y_mps \[0.2, 0.8\] does not contain 0"):
        ranges_from_metadata(metadata)


def test_a_missing_bundle_is_one_line(tmp_path):
    with pytest.raises(RangeError, match="cannot read policy bundle .*missing") as info:
        load_ranges(tmp_path / "nope")
    assert "\n" not in str(info.value)


def test_key_decoder():
    d = KeyDecoder()
    assert d.feed(b"w a\x1b[A\x1b[D\x1bOB+") == ["w", "space", "a", "up", "left", "down", "+"]
    assert d.feed(b"\x03\x04") == ["ctrl-c", "ctrl-d"]
    assert d.feed(b"\x1b[1;5C") == []  # ctrl-right: a sequence we do not bind, skipped whole
    # A sequence split across two reads is completed by the second.
    assert d.feed(b"\x1b[") == [] and d.feed(b"Bw") == ["down", "w"]
    assert d.feed(b"\x1b") == [] and d.flush() == ["esc"]  # Escape alone, then nothing
    assert isinstance(d.feed(bytes(range(256))), list)  # any bytes at all: keys, no exception
