"""The only module that imports OMPL (2.0 nanobind bindings).

Everything returned from here is plain numpy/Python: OMPL objects are created
and dropped inside each call (or owned by a small object the caller drops), so
no "nanobind: leaked ..." lines appear at exit.

* :class:`CurveDistance` -- Reeds-Shepp (backward allowed) or Dubins distance
  at a radius, ~1-3 us a call: the search's non-holonomic heuristic.
* :class:`CurvePath` -- dense samples of the Reeds-Shepp/Dubins connection
  between two poses, with the driving direction per sample.
* :func:`solve_control` -- control-based RRT, KPIECE1, EST (and SST when this
  wheel binds it; detected at run time) over a propagator that applies one
  library primitive per control; returns the primitive indices.
* :func:`solve_geometric` -- RRTConnect / RRT* in the Reeds-Shepp or Dubins
  state space with a body-footprint validity check; returns the dense curve.
"""
from __future__ import annotations

import contextlib
import logging
import math
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcnav.planning.goal import SEARCH_MARGIN
from arcnav.se2 import PoseLike
from arcnav.signals import deferred

log = logging.getLogger(__name__)

__all__ = [
    "CurveDistance", "CurvePath", "control_planners", "geometric_planners", "solve_control",
    "solve_geometric", "OmplResult", "set_seed",
]


def _ompl() -> tuple[Any, Any, Any, Any]:
    from ompl import base as ob  # noqa: PLC0415
    from ompl import control as oc
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_NONE)
    return ob, oc, og, ou


def set_seed(seed: int) -> None:
    """Seed OMPL's seed generator: the RNGs OMPL creates from now on draw from ``seed``.

    Front ends do not call this: a request carries its seed (:class:`arcnav.planning.service.PlanRequest`)
    and :func:`solve_control` / :func:`solve_geometric` seed their own solve with it.
    """
    _, _, _, ou = _ompl()
    # OMPL ignores a seed of 0 (it warns and keeps drawing from the clock): 0 is mapped to a fixed other seed
    ou.RNG.setSeed(int(seed) if int(seed) != 0 else _SEED_FOR_ZERO)


_SEED_FOR_ZERO = 0x9E3779B9   # what seed 0 means to OMPL here (any fixed non-zero value would do)


class _SeedLock:
    """OMPL's seed generator is one per process (C++ static): one seeded solve at a time holds it.

    A solve seeds the generator, then builds its planner and samplers (each takes its RNG's seed from the
    generator) and runs; a second thread's solve would draw from the same generator and make both
    irreproducible, so solves are serialised. This is the one process-wide thing of the adapter, and it
    exists because OMPL's is.
    """

    lock = threading.Lock()

    @classmethod
    @contextlib.contextmanager
    def seeded(cls, seed: int) -> Iterator[None]:
        with cls.lock:
            set_seed(seed)
            yield


def _curve_space(radius_m: float, reverse: bool) -> Any:
    ob = _ompl()[0]
    return ob.ReedsSheppStateSpace(float(radius_m)) if reverse else ob.DubinsStateSpace(float(radius_m))


class CurveDistance:
    """``d(a, b)``: length (m) of the shortest Reeds-Shepp/Dubins path between poses."""

    def __init__(self, radius_m: float, reverse: bool) -> None:
        self._space = _curve_space(radius_m, reverse)
        self._a = self._space.allocState()
        self._b = self._space.allocState()

    def __call__(self, a: PoseLike, b: PoseLike) -> float:
        sa, sb = self._a, self._b
        sa.setX(float(a[0]))
        sa.setY(float(a[1]))
        sa.setYaw(float(a[2]))
        sb.setX(float(b[0]))
        sb.setY(float(b[1]))
        sb.setYaw(float(b[2]))
        return float(self._space.distance(sa, sb))

    def close(self) -> None:
        self._a = self._b = self._space = None


def _directions(poses: NDArray[np.float64]) -> NDArray[np.int64]:
    """+1/-1 per sample: whether the motion to the next sample goes along the heading."""
    d = np.diff(poses[:, :2], axis=0)
    dot = np.cos(poses[:-1, 2]) * d[:, 0] + np.sin(poses[:-1, 2]) * d[:, 1]
    dirs = np.where(dot >= 0, 1, -1)
    return np.concatenate([dirs, dirs[-1:]]) if len(dirs) else np.ones(len(poses), dtype=np.int64)


class CurvePath:
    """Dense samples ``(N, 3)`` of the Reeds-Shepp/Dubins connection and directions ``(N,)``."""

    def __init__(self, radius_m: float, reverse: bool, spacing_m: float = 0.05) -> None:
        self._space = _curve_space(radius_m, reverse)
        self._a = self._space.allocState()
        self._b = self._space.allocState()
        self._o = self._space.allocState()
        self.spacing_m = float(spacing_m)

    def __call__(self, a: PoseLike, b: PoseLike, keep: Callable[[NDArray[np.float64]], bool] | None = None
                 ) -> tuple[NDArray[np.float64] | None, NDArray[np.int64] | None]:
        """Samples of the connection from ``a`` to ``b`` every ``spacing_m`` at most, and their directions.

        ``keep`` (samples -> bool) is asked first on every sixth sample (OMPL interpolates a sample at a time,
        the dear part): when it says no, ``(None, None)`` is returned without the dense samples.
        """
        sp = self._space
        for s, p in ((self._a, a), (self._b, b)):
            s.setX(float(p[0]))
            s.setY(float(p[1]))
            s.setYaw(float(p[2]))
        length = float(sp.distance(self._a, self._b))
        n = max(2, int(math.ceil(length / self.spacing_m)) + 1)
        if keep is not None:
            every = 6
            n = (max(1, int(math.ceil((n - 1) / every)))) * every + 1  # the coarse samples are dense ones
            if not keep(self._samples(np.linspace(0.0, 1.0, n)[::every])):
                return None, None
        out = self._samples(np.linspace(0.0, 1.0, n))
        return out, _directions(out)

    def _samples(self, ts: NDArray[np.float64]) -> NDArray[np.float64]:
        sp, o = self._space, self._o
        out = np.empty((len(ts), 3))
        for i, t in enumerate(ts.tolist()):
            sp.interpolate(self._a, self._b, t, o)
            out[i] = (o.getX(), o.getY(), o.getYaw())
        return out


@dataclass(frozen=True)
class OmplResult:
    """Plain result of an OMPL run: primitive indices (control) or a dense curve (geometric)."""

    solved: bool
    exact: bool
    time_s: float
    primitive_indices: tuple[int, ...] = ()
    curve: NDArray[np.float64] | None = None
    curve_dirs: NDArray[np.int64] | None = None
    states: int = 0
    status: str = ""


def control_planners() -> tuple[str, ...]:
    """Control-based planners this wheel can construct (SST/PDST detected at run time)."""
    ob, oc, _, _ = _ompl()
    sp = ob.SE2StateSpace()
    b = ob.RealVectorBounds(2)
    b.setLow(0.0)
    b.setHigh(1.0)
    sp.setBounds(b)
    cs = oc.RealVectorControlSpace(sp, 1)
    cb = ob.RealVectorBounds(1)
    cb.setLow(0.0)
    cb.setHigh(1.0)
    cs.setBounds(cb)
    si = oc.SpaceInformation(sp, cs)
    out = []
    for name in ("RRT", "KPIECE1", "EST", "SST", "PDST"):
        cls = getattr(oc, name, None)
        if cls is None:
            continue
        try:
            cls(si)
        except Exception:  # noqa: BLE001 - "no constructor defined" in some wheels
            continue
        out.append(name)
    return tuple(out)


def geometric_planners() -> tuple[str, ...]:
    return ("RRTConnect", "RRTstar")


def _se2_bounds(ob: Any, bounds: tuple[float, float, float, float]) -> Any:
    b = ob.RealVectorBounds(2)
    b.setLow(0, float(bounds[0]))
    b.setLow(1, float(bounds[1]))
    b.setHigh(0, float(bounds[2]))
    b.setHigh(1, float(bounds[3]))
    return b


def solve_control(planner: str, bounds: tuple[float, float, float, float], start: PoseLike,
                  goal: PoseLike, tol_xy_m: float, tol_theta_rad: float,
                  displacements: NDArray[np.float64], cycle_free: Callable[[NDArray[np.float64], int], bool],
                  time_limit_s: float, seed: int = 0) -> OmplResult:
    """Control-based planning with one primitive per control, seeded with ``seed`` (the same seed, the same plan).

    ``cycle_free(pose, k)`` says whether primitive ``k`` started at ``pose`` is
    collision-free; a colliding cycle is propagated to an invalid state.
    """
    with _SeedLock.seeded(seed):
        return _solve_control(planner, bounds, start, goal, tol_xy_m, tol_theta_rad, displacements, cycle_free,
                              time_limit_s)


def _solve_control(planner: str, bounds: tuple[float, float, float, float], start: PoseLike,
                   goal: PoseLike, tol_xy_m: float, tol_theta_rad: float,
                   displacements: NDArray[np.float64], cycle_free: Callable[[NDArray[np.float64], int], bool],
                   time_limit_s: float) -> OmplResult:
    import time  # noqa: PLC0415

    ob, oc, _, _ = _ompl()
    K = len(displacements)
    D = np.asarray(displacements, dtype=float)
    sp = ob.SE2StateSpace()
    sp.setBounds(_se2_bounds(ob, bounds))
    cs = oc.RealVectorControlSpace(sp, 1)
    cb = ob.RealVectorBounds(1)
    cb.setLow(0.0)
    cb.setHigh(float(K))
    cs.setBounds(cb)
    ss = oc.SimpleSetup(cs)
    xmin, ymin, xmax, ymax = bounds
    BAD = 1e9

    def valid(s: Any) -> bool:
        x, y = s.getX(), s.getY()
        inside: bool = xmin <= x < xmax and ymin <= y < ymax
        return inside

    def propagate(s: Any, control: Any, duration: float, result: Any) -> None:
        k = min(K - 1, max(0, int(control[0])))
        x, y, th = s.getX(), s.getY(), s.getYaw()
        if not cycle_free(np.array([x, y, th]), k):
            result.setX(BAD)
            result.setY(BAD)
            result.setYaw(th)
            return
        c, sn = math.cos(th), math.sin(th)
        dx, dy, dth = D[k]
        result.setX(x + c * dx - sn * dy)
        result.setY(y + sn * dx + c * dy)
        result.setYaw(math.remainder(th + dth, 2.0 * math.pi))

    ss.setStateValidityChecker(valid)
    ss.setStatePropagator(propagate)
    si = ss.getSpaceInformation()
    si.setPropagationStepSize(1.0)
    si.setMinMaxControlDuration(1, 1)
    gx, gy, gth = (float(v) for v in goal)
    free_heading = tol_theta_rad >= math.pi

    class _Goal(ob.GoalRegion):  # type: ignore[name-defined, misc]  # OMPL (nanobind) is untyped: ob.GoalRegion is an Any base to mypy
        def __init__(self, si_: Any) -> None:
            super().__init__(si_)
            self.setThreshold(SEARCH_MARGIN * tol_xy_m)

        def distanceGoal(self, s: Any) -> float:  # noqa: N802 - OMPL's name
            d = math.hypot(s.getX() - gx, s.getY() - gy)
            if not free_heading:
                e = abs(math.remainder(s.getYaw() - gth, 2.0 * math.pi)) - SEARCH_MARGIN * tol_theta_rad
                if e > 0:
                    d += 10.0 * e
            return d

    st = sp.allocState()
    st.setX(float(start[0]))
    st.setY(float(start[1]))
    st.setYaw(float(start[2]))
    ss.setStartState(st)
    g = _Goal(si)
    ss.setGoal(g)
    cls = getattr(oc, planner)
    pl = cls(si)
    if planner == "RRT" and hasattr(pl, "setGoalBias"):
        pl.setGoalBias(0.05)
    ss.setPlanner(pl)
    t0 = time.perf_counter()
    with deferred():   # the validity callbacks run inside OMPL: a signal waits for the solve to end
        status = ss.solve(float(time_limit_s))
    dt = time.perf_counter() - t0
    exact = bool(ss.haveExactSolutionPath())
    idx: tuple[int, ...] = ()
    if exact:
        path = ss.getSolutionPath()
        n = path.getControlCount()
        idx = tuple(min(K - 1, max(0, int(path.getControl(i)[0]))) for i in range(n))
        del path
    res = OmplResult(solved=exact, exact=exact, time_s=dt, primitive_indices=idx, status=str(status))
    del ss, pl, g, si, cs, sp, st
    return res


def solve_geometric(planner: str, radius_m: float, reverse: bool, bounds: tuple[float, float, float, float],
                    start: PoseLike, goal: PoseLike, goal_threshold_m: float,
                    pose_free: Callable[[float, float, float], bool], time_limit_s: float,
                    resolution_m: float = 0.05, seed: int = 0) -> OmplResult:
    """RRTConnect / RRT* in the Reeds-Shepp (``reverse``) or Dubins space, seeded with ``seed``.

    ``pose_free(x, y, theta)`` checks the body footprint at one pose; motions
    are checked every ``resolution_m`` along the curve. Returns the solution
    as a dense curve ``(N, 3)`` with its driving directions.
    """
    with _SeedLock.seeded(seed):
        return _solve_geometric(planner, radius_m, reverse, bounds, start, goal, goal_threshold_m, pose_free,
                                time_limit_s, resolution_m)


def _solve_geometric(planner: str, radius_m: float, reverse: bool, bounds: tuple[float, float, float, float],
                     start: PoseLike, goal: PoseLike, goal_threshold_m: float,
                     pose_free: Callable[[float, float, float], bool], time_limit_s: float,
                     resolution_m: float) -> OmplResult:
    import time  # noqa: PLC0415

    ob, _, og, _ = _ompl()
    sp = _curve_space(radius_m, reverse)
    sp.setBounds(_se2_bounds(ob, bounds))
    ss = og.SimpleSetup(sp)
    ss.setStateValidityChecker(lambda s: bool(pose_free(s.getX(), s.getY(), s.getYaw())))
    si = ss.getSpaceInformation()
    extent = max(1e-6, float(sp.getMaximumExtent()))
    si.setStateValidityCheckingResolution(min(0.5, resolution_m / extent))
    a = sp.allocState()
    b = sp.allocState()
    for s, p in ((a, start), (b, goal)):
        s.setX(float(p[0]))
        s.setY(float(p[1]))
        s.setYaw(float(p[2]))
    ss.setStartAndGoalStates(a, b, float(goal_threshold_m))
    pl = og.RRTConnect(si) if planner == "RRTConnect" else og.RRTstar(si)
    ss.setPlanner(pl)
    t0 = time.perf_counter()
    with deferred():   # the validity callbacks run inside OMPL: a signal waits for the solve to end
        status = ss.solve(float(time_limit_s))
    exact = bool(ss.haveExactSolutionPath())
    curve = dirs = None
    if exact:
        if planner == "RRTConnect":
            ss.simplifySolution(min(1.0, max(0.05, 0.2 * time_limit_s)))
        path = ss.getSolutionPath()
        length = float(path.length())
        path.interpolate(max(2, int(math.ceil(length / 0.02)) + 1))
        n = path.getStateCount()
        curve = np.array([[path.getState(i).getX(), path.getState(i).getY(), path.getState(i).getYaw()] for i in range(n)])
        dirs = _directions(curve)
        del path
    dt = time.perf_counter() - t0
    res = OmplResult(solved=exact, exact=exact, time_s=dt, curve=curve, curve_dirs=dirs, status=str(status))
    del ss, pl, si, sp, a, b
    return res
