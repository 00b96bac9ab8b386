"""The reader toolkit (arcnav.fields): one check per kind of field, shared by every file format, and the unit rule."""
from __future__ import annotations

import logging
import math

import pytest

from arcnav.errors import InputError
from arcnav.fields import angle_rad, looks_like_other_unit, mapping, number


def test_number_reads_kinds_ranges_and_nulls():
    assert number(2, "f", "x") == 2.0 and isinstance(number(2, "f", "x"), float)
    assert number(3.0, "f", "n", kind=int) == 3 and isinstance(number(3.0, "f", "n", kind=int), int)
    assert number(None, "f", "x", allow_none=True) is None
    for bad, words in ((True, "must be a number, got bool"), ("3", "must be a number"), (math.nan, "finite"),
                       (10**400, "digit")):
        with pytest.raises(InputError, match=words):
            number(bad, "f.yaml", "x")
    with pytest.raises(InputError, match="f.yaml: n must be an integer, got 2.5"):
        number(2.5, "f.yaml", "n", kind=int)
    with pytest.raises(InputError, match=r"must be in \[0, 252\], got 300"):
        number(300, "f", "id", kind=int, lo=0, hi=252)
    with pytest.raises(InputError, match="must be at least 1, got 0"):
        number(0, "f", "n", lo=1)
    with pytest.raises(InputError, match="must be positive"):
        number(0.0, "f", "x", positive=True)


def test_mapping_names_unknown_and_missing_keys():
    assert mapping({"a": 1}, "f", "sec", allowed={"a", "b"}, required={"a"}) == {"a": 1}
    with pytest.raises(InputError, match=r"sec has unknown key\(s\) c \(allowed: a, b\)"):
        mapping({"a": 1, "c": 2}, "f", "sec", allowed={"a", "b"})
    with pytest.raises(InputError, match="sec is missing 'b'"):
        mapping({"a": 1}, "f", "sec", required={"a", "b"})
    with pytest.raises(InputError, match="must be a mapping"):
        mapping([1], "f", "sec")


def test_angles_that_look_like_the_other_unit_are_warned_about(caplog):
    assert looks_like_other_unit(1.5708, "deg") and looks_like_other_unit(-3.1416, "deg")
    assert not looks_like_other_unit(90.0, "deg") and not looks_like_other_unit(0.0, "deg")
    assert looks_like_other_unit(90.0, "rad") and not looks_like_other_unit(3.0, "rad")
    with caplog.at_level(logging.WARNING, logger="arcnav.fields"):
        assert angle_rad(90.0, "m.yaml", "start theta_deg", "deg") == pytest.approx(math.pi / 2)
        assert not caplog.records
        angle_rad(1.5708, "m.yaml", "start theta_deg", "deg")
    assert "m.yaml: start theta_deg 1.5708 looks like radians (the field is in degrees)" in caplog.text


def test_the_formats_share_the_toolkits_messages(tmp_path):
    """A servo map, a physics file and a library refuse a bad number with the same words."""
    from arcnav.primitives.library import _num as lib_num
    from arcnav.robot.servomap import _num as servo_num
    from arcnav.sim.physics import _num as phys_num

    msgs = []
    for f in (lambda: lib_num("f", "x", "3"), lambda: servo_num("f", "x", "3"), lambda: phys_num("f", "x", "3")):
        with pytest.raises(InputError) as e:
            f()
        msgs.append(e.value.one_line())
    assert len(set(msgs)) == 1, msgs
