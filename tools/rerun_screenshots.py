"""Screenshots of Rerun recordings in the real viewer, rendered headless (README figures come from here).

Needs a Vulkan driver; on a machine without a GPU, the software one::

    apt-get install -y --no-install-recommends mesa-vulkan-drivers libvulkan1

Shoot given recordings at chosen cycles (``end`` = the last cycle)::

    python tools/rerun_screenshots.py plan.rrd run.rrd --at 0 --at 29 --at end --out shots/

or build the README demo (the wall-corner plan, and the run past the hidden
crate, seed 0) and write the README's figures (``rerun_plan.png``,
``rerun_run_end.png``, ``rerun_run_contact.png``)::

    python tools/rerun_screenshots.py --demo --out docs/figures

Every recording goes into one viewer, in the order given; with ``--stream``
(always in ``--demo``) the way ``rerun run.rrd`` streams a file into an
already open viewer, so the shots also show that each kind opens in its own
layout. The viewer is the native binary shipped in
the ``rerun-sdk`` wheel, started ``--headless`` on a free localhost port and
driven through ``rerun.experimental.ViewerClient`` (open, set the time on the
``cycle`` timeline, save a screenshot); it is stopped at the end. Files are
named ``<recording stem>_cycle<k>.png`` (``_open.png``: as the viewer opened it); ``--palette`` (default on) stores
them as 256-colour PNGs (a fraction of the size).
"""
from __future__ import annotations

import argparse
import json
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


def load(client: ViewerClient, rrd: Path, stream: bool = False) -> str:
    """Bring ``rrd`` into the viewer and make it the active recording; return its store id.

    ``stream``: the way ``rerun FILE.rrd`` does beside an open viewer (the
    CLI streams the file into it); else the viewer opens the file itself.
    """
    if stream:
        before = {r.store_id for r in client.get_state().recordings}
        port = client.url.rsplit(":", 1)[1].split("/")[0]
        subprocess.run([str(viewer_binary()), "--port", port, str(rrd)], check=True, timeout=120,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        store = None
        for _ in range(100):
            new = [r.store_id for r in client.get_state().recordings if r.store_id not in before]
            if new:
                store = new[0]
                break
            time.sleep(0.2)
        if store is None:
            raise SystemExit(f"rerun_screenshots: {rrd}: nothing arrived in the viewer")
    else:
        res = client.open(str(rrd.resolve()))
        if not res.store_ids:
            raise SystemExit(f"rerun_screenshots: {rrd}: the viewer opened no recording")
        store = res.store_ids[0]
    # Wait until the timelines stop growing (all chunks in).
    last = None
    for _ in range(100):
        span = _cycle_range(client, store)
        if span is not None and span == last and not client.get_state().loading:
            break
        last = span
        time.sleep(0.3)
    return store


def shoot(client: ViewerClient, store: str, at: str, path: Path, palette: bool = True, settle_s: float = 1.0,
          zoom: Sequence[float] | None = None) -> Path:
    """Save a screenshot of recording ``store`` at cycle ``at`` (int, ``start``, ``end``, or ``open``: untouched)."""
    if zoom is not None:
        zoom_2d(client, zoom)
    span = _cycle_range(client, store)
    if at != "open" and span is not None:
        k = span[1] if at == "end" else span[0] if at == "start" else min(max(int(at), span[0]), span[1])
        client.set_time("cycle", sequence=k, play_state="paused", recording=store)
    time.sleep(settle_s)
    if path.exists():
        path.unlink()
    client.save_screenshot(str(path.resolve()))
    for _ in range(100):
        if path.exists() and path.stat().st_size > 0:
            break
        time.sleep(0.1)
    if palette:
        img = Image.open(path).convert("RGB")
        img.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
    log.info("%s", path)
    return path


def _cycle_of(at: str, store_span: tuple[int, int] | None) -> str:
    if at in ("open", "start", "end") or store_span is None:
        return at
    return str(min(max(int(at), store_span[0]), store_span[1]))


def demo(client: ViewerClient, work: Path, out: Path, palette: bool = True) -> list[Path]:
    """The README figures: the wall-corner plan, and the run past the hidden crate (seed 0), streamed
    into one viewer one after the other; the run at its first contact (zoomed on it and the goal) and at its end."""
    from arcnav.cli.main import run  # noqa: PLC0415

    plan, rrd, log_path = work / "wall_corner_plan.rrd", work / "wall_corner_run.rrd", work / "run.jsonl"
    for argv in (["plan", str(ROOT / "maps/wall_corner.yaml"), "--rrd", str(plan)],
                 ["run", str(ROOT / "maps/wall_corner.yaml"), "--world", str(ROOT / "maps/worlds/wall_corner_hidden.yaml"),
                  "--seed", "0", "--rrd", str(rrd), "--log", str(log_path)]):
        code = run(argv)
        if code != 0:
            raise SystemExit(f"rerun_screenshots: arcnav {' '.join(argv)} exited with {code}")
    records = [json.loads(x) for x in log_path.read_text().splitlines()]
    contact = next(r for r in records if r.get("type") == "cycle" and r["contacts"])
    x, y = contact["estimate"][:2]
    gx, gy = records[0]["goal"][:2]
    box = (min(x, gx) - 2.0, min(y, gy) - 1.6, max(x, gx) + 1.0, max(y, gy) + 1.0)
    shots = [shoot(client, load(client, plan, stream=True), "12", out / "rerun_plan.png", palette)]
    store = load(client, rrd, stream=True)
    shots.append(shoot(client, store, "end", out / "rerun_run_end.png", palette))
    shots.append(shoot(client, store, str(contact["cycle"]), out / "rerun_run_contact.png", palette,
                       zoom=box))
    return shots


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rrd", nargs="*", type=Path, help="recordings to shoot, in this order, in one viewer")
    ap.add_argument("--at", action="append", default=[], metavar="CYCLE",
                    help="cycle to shoot at (int, 'start', 'end', or 'open': as the viewer opens it); repeatable; "
                         "default: open")
    ap.add_argument("--out", type=Path, required=True, help="directory of the screenshots")
    ap.add_argument("--size", default="1600x1000", help="viewer window size in points (default 1600x1000)")
    ap.add_argument("--zoom", metavar="XMIN,YMIN,XMAX,YMAX", help="show this world box (m) in the 2D view")
    ap.add_argument("--stream", action="store_true",
                    help="stream each file in as 'rerun FILE.rrd' does beside an open viewer (default: open it)")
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
    for rrd in args.rrd:
        if not rrd.exists():
            print(f"rerun_screenshots: {rrd}: no such file", file=sys.stderr)
            return 2
    for at in args.at:
        if at not in ("open", "start", "end") and not at.lstrip("-").isdigit():
            print(f"rerun_screenshots: --at: want a cycle number, start, end or open, got {at!r}", file=sys.stderr)
            return 2
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    args.out.mkdir(parents=True, exist_ok=True)
    palette = not args.no_palette
    with tempfile.TemporaryDirectory() as tmp, headless_viewer(args.size, Path(tmp) / "viewer.log") as client:
        if args.demo:
            demo(client, Path(tmp), args.out, palette)
        for rrd in args.rrd:
            store = load(client, rrd, args.stream)
            suffix = "_zoom" if zoom else ""
            for at in args.at or ["open"]:
                k = _cycle_of(at, _cycle_range(client, store))
                tag = f"_cycle{k}" if k.lstrip("-").isdigit() else f"_{k}"
                shoot(client, store, at, args.out / f"{rrd.stem}{suffix}{tag}.png", palette, zoom=zoom)
    return 0


if __name__ == "__main__":
    sys.exit(main())
