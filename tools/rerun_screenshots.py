"""Screenshots of Rerun recordings in the real viewer, rendered headless (README figures come from here).

Needs a Vulkan driver; on a machine without a GPU, the software one::

    apt-get install -y --no-install-recommends mesa-vulkan-drivers libvulkan1

Shoot given recordings at chosen cycles (``end`` = the last cycle)::

    python tools/rerun_screenshots.py plan.rrd run.rrd --at 0 --at 29 --at end --out shots/

or build the README demo (the wall-corner plan, and the run past the hidden
crate, seed 0) and write the README's figures::

    python tools/rerun_screenshots.py --demo --out docs/figures

Every recording is opened in one viewer, in the order given (as a user who
runs ``rerun run.rrd`` beside an open plan does), so the shots also show that
each kind opens in its own layout. The viewer is the native binary shipped in
the ``rerun-sdk`` wheel, started ``--headless`` on a free localhost port and
driven through ``rerun.experimental.ViewerClient`` (open, set the time on the
``cycle`` timeline, save a screenshot); it is stopped at the end. Files are
named ``<recording stem>_cycle<k>.png``; ``--palette`` (default on) stores
them as 256-colour PNGs (a fraction of the size).
"""
from __future__ import annotations

import argparse
import logging
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import rerun as rr
from PIL import Image
from rerun.experimental import ViewerClient

log = logging.getLogger("rerun_screenshots")

ROOT = Path(__file__).resolve().parents[1]
#: How long the viewer shows its start-up notice (s).
STARTUP_NOTICE_S = 6.0


def viewer_binary() -> Path:
    """The native viewer inside the rerun-sdk wheel (not the Python wrapper on PATH)."""
    exe = Path(rr.__file__).resolve().parents[1] / "rerun_cli" / "rerun"
    if not exe.exists():
        raise SystemExit(f"rerun_screenshots: the viewer binary {exe} is missing (is rerun-sdk installed?)")
    return exe


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def headless_viewer(size: str = "1600x1000", log_path: Path | None = None) -> Iterator[ViewerClient]:
    """A headless native viewer on a free localhost port; yields a connected client, stops the viewer after."""
    port = _free_port()
    started = time.monotonic()
    out = open(log_path, "w") if log_path is not None else subprocess.DEVNULL  # noqa: SIM115
    proc = subprocess.Popen([str(viewer_binary()), "--headless", "--bind", "127.0.0.1", "--port", str(port),
                             "--window-size", size, "--hide-welcome-screen"], stdout=out, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60.0
        while True:
            if proc.poll() is not None:
                raise SystemExit(f"rerun_screenshots: the viewer exited with {proc.returncode} "
                                 "(no Vulkan driver? see the module doc)")
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise SystemExit("rerun_screenshots: the viewer did not start within 60 s") from None
                time.sleep(0.2)
        client = ViewerClient(f"rerun+http://127.0.0.1:{port}/proxy")
        # Let the start-up notice ("Headless viewer running at ...") fade before the first shot.
        time.sleep(max(0.0, started + STARTUP_NOTICE_S - time.monotonic()))
        yield client
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
        if out is not subprocess.DEVNULL:
            out.close()


def _cycle_range(client: ViewerClient, store_id: str) -> tuple[int, int] | None:
    for r in client.get_state().recordings:
        if r.store_id == store_id:
            for t in r.timelines:
                if t.name == "cycle":
                    return int(t.start), int(t.end)
    return None


def zoom_2d(client: ViewerClient, box: Sequence[float]) -> None:
    """Show the world box ``(xmin, ymin, xmax, ymax)`` (m) in the recording's 2D view.

    Edits the active blueprint's ``VisualBounds2D`` (the view's frame has y
    flipped, see ``arcnav.viz.rerun_common``).
    """
    xmin, ymin, xmax, ymax = (float(v) for v in box)
    bp = client.get_blueprint()
    doc = bp.blueprint
    views = [k for k, v in doc.items() if v.get("ViewBlueprint", {}).get("class_identifier") == "2D"]
    if not views:
        raise SystemExit("rerun_screenshots: --zoom: the recording's blueprint has no 2D view")
    doc[f"{views[0]}/VisualBounds2D"] = {"VisualBounds2D": {"range": {"x_range": [xmin, xmax], "y_range": [-ymax, -ymin]}}}
    client.set_blueprint(doc, store_id=bp.store_id)


def shoot(client: ViewerClient, rrd: Path, cycles: Sequence[str], out_dir: Path, palette: bool = True,
          settle_s: float = 1.0, zoom: Sequence[float] | None = None, suffix: str = "") -> list[Path]:
    """Open ``rrd`` in the viewer and save a screenshot at each of ``cycles`` (ints or ``end``)."""
    res = client.open(str(rrd.resolve()))
    if not res.store_ids:
        raise SystemExit(f"rerun_screenshots: {rrd}: the viewer opened no recording")
    store = res.store_ids[0]
    if zoom is not None:
        zoom_2d(client, zoom)
    span = None
    for _ in range(50):  # the chunk index first, then the timelines
        span = _cycle_range(client, store)
        if span is not None and not client.get_state().loading:
            break
        time.sleep(0.2)
    shots = []
    for c in cycles or ["start"]:
        if span is None:
            k = None
        elif c == "end":
            k = span[1]
        elif c == "start":
            k = span[0]
        else:
            k = min(max(int(c), span[0]), span[1])
        if k is not None:
            client.set_time("cycle", sequence=k, play_state="paused", recording=store)
        time.sleep(settle_s)
        path = out_dir / (f"{rrd.stem}{suffix}_cycle{k}.png" if k is not None else f"{rrd.stem}{suffix}.png")
        client.save_screenshot(str(path.resolve()))
        for _ in range(50):
            if path.exists() and path.stat().st_size > 0:
                break
            time.sleep(0.1)
        if palette:
            img = Image.open(path).convert("RGB")
            img.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
        log.info("%s", path)
        shots.append(path)
    return shots


def demo_recordings(work: Path) -> tuple[Path, Path]:
    """The README demo: the wall-corner plan, and the run past the hidden crate (seed 0)."""
    from arcnav.cli.main import main  # noqa: PLC0415

    plan, run = work / "wall_corner_plan.rrd", work / "wall_corner_run.rrd"
    for argv in (["plan", str(ROOT / "maps/wall_corner.yaml"), "--rrd", str(plan)],
                 ["run", str(ROOT / "maps/wall_corner.yaml"), "--world", str(ROOT / "maps/worlds/wall_corner_hidden.yaml"),
                  "--seed", "0", "--rrd", str(run)]):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
        if code not in (0, None):
            raise SystemExit(f"rerun_screenshots: arcnav {' '.join(argv)} exited with {code}")
    return plan, run


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rrd", nargs="*", type=Path, help="recordings to shoot, in this order, in one viewer")
    ap.add_argument("--at", action="append", default=[], metavar="CYCLE",
                    help="cycle to shoot at (int, 'start' or 'end'); repeatable; default: the start")
    ap.add_argument("--out", type=Path, required=True, help="directory of the screenshots")
    ap.add_argument("--size", default="1600x1000", help="viewer window size in points (default 1600x1000)")
    ap.add_argument("--zoom", metavar="XMIN,YMIN,XMAX,YMAX", help="show this world box (m) in the 2D view")
    ap.add_argument("--demo", action="store_true", help="build the README demo recordings and shoot the README figures")
    ap.add_argument("--no-palette", action="store_true", help="keep full-colour PNGs")
    args = ap.parse_args(argv)
    zoom = None
    if args.zoom is not None:
        try:
            zoom = [float(v) for v in args.zoom.split(",")]
        except ValueError:
            zoom = []
        if len(zoom) != 4 or not (zoom[0] < zoom[2] and zoom[1] < zoom[3]):
            print(f"rerun_screenshots: --zoom: want XMIN,YMIN,XMAX,YMAX with XMIN < XMAX, YMIN < YMAX, got {args.zoom!r}",
                  file=sys.stderr)
            return 2
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, headless_viewer(args.size, Path(tmp) / "viewer.log") as client:
        if args.demo:
            plan, run = demo_recordings(Path(tmp))
            shoot(client, plan, ["12"], args.out, not args.no_palette)
            shoot(client, run, ["29", "end"], args.out, not args.no_palette)
        for rrd in args.rrd:
            if not rrd.exists():
                print(f"rerun_screenshots: {rrd}: no such file", file=sys.stderr)
                return 2
            shoot(client, rrd, args.at, args.out, not args.no_palette, zoom=zoom, suffix="_zoom" if zoom else "")
    return 0


if __name__ == "__main__":
    sys.exit(main())
