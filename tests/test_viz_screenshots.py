"""The real Rerun viewer, headless: a plan recording's screenshot shows the turn-sense arcs.

Needs a Vulkan driver (``mesa-vulkan-drivers`` gives a software one); skipped
without one. Drives ``tools/rerun_screenshots.py`` as a user would.
"""
from __future__ import annotations

import glob
import importlib.util
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from test_viz_cases import box_map, chained_plan, library

from arcnav.viz import palette as pal
from arcnav.viz.rerun_log import log_plan_recording

TOOL = Path(__file__).resolve().parents[1] / "tools" / "rerun_screenshots.py"
HAVE_VULKAN = bool(glob.glob("/usr/share/vulkan/icd.d/*.json") or glob.glob("/etc/vulkan/icd.d/*.json"))



def _tool():
    spec = importlib.util.spec_from_file_location("rerun_screenshots", TOOL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _pixels_near(img: np.ndarray, rgba, tol: int = 40) -> int:
    return int((np.abs(img[..., :3].astype(int) - np.array(rgba[:3])).max(axis=-1) < tol).sum())


@pytest.mark.skipif(not HAVE_VULKAN, reason="no Vulkan driver for the headless viewer")
def test_plan_screenshot_shows_the_turn_sense_arcs(tmp_path):
    lib = library()
    rrd = tmp_path / "plan.rrd"
    log_plan_recording(rrd, box_map(), chained_plan(lib), lib)
    tool = _tool()
    assert tool.main([str(rrd), "--at", "3", "--out", str(tmp_path), "--no-palette"]) == 0
    shot = tmp_path / "plan_cycle3.png"
    img = np.asarray(Image.open(shot).convert("RGB"))
    assert img.shape[0] >= 800 and img.shape[1] >= 1200
    # the 2D view is the left part of the window; each turn sense of the plan is drawn there
    view = img[:, : int(0.65 * img.shape[1])]
    for c in (pal.TURN_CCW, pal.TURN_CW, pal.TURN_STRAIGHT):
        assert _pixels_near(view, c) > 100, c
    # and the light free space of the map, not a blank capture
    assert _pixels_near(view, (pal.FREE_U8,) * 3, tol=8) > 100_000


def test_bad_arguments_are_exit_2(tmp_path, capsys):
    tool = _tool()
    assert tool.main([str(tmp_path / "missing.rrd"), "--out", str(tmp_path)]) == 2
    assert tool.main(["--zoom", "1,2,3", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no such file" in err and "--zoom" in err
