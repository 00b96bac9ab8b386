// arcnav.planning._core: the compiled part of the planner (issue 22).
//
// Three pieces, each the compiled twin of a Python reference that stays in the package and is tested
// against it:
//
// * LatticeCore -- the weighted A* over whole gait cycles of arcnav/planning/lattice.py
//   (`lattice_search`): the open list, the closed set, every successor's conservative collision test
//   (disc covers on the distance field), the clearance cost, the heuristic (corridor distance and the
//   motion table) and the goal test. The search stops and hands control back to Python at the points
//   where the Python search runs Python code (every 64 expansions for the limits and the goal flood,
//   near the goal for the analytic connections), so both make the same decisions in the same order.
//   The arithmetic is written in the order numpy evaluates the reference's expressions, with libm's
//   sin/cos/fmod/sqrt like Python's math module, and compiled without floating-point contraction:
//   the same inputs give the same plan bit for bit (tests/test_planning_core.py).
// * build_motion_table -- the obstacle-free cost-to-go of the library's own lattice (both directions,
//   direction switches charged), a backward Dijkstra over a window of relative poses about the goal
//   (arcnav/planning/motion_table.py has its documentation).
// * check_each -- the goal flood's batched test of footprint k at many poses.
//
// Exactness of the fast paths: the distance field f is the Euclidean distance transform of the
// blocked sub-cells (times the sub-cell size h), which is 1-Lipschitz between cell centres. So for
// discs i of one footprint with centres c_i (start frame) around a bounding point b and radii R_i,
// f[cell(p_b)] >= max_i(|c_i - b| + R_i) + (sqrt 2 + 1) h + eps implies f[cell(p_i)] >= R_i for every
// disc: the per-disc test would pass. The fast path only skips work whose answer it knows; it never
// changes an answer.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <queue>
#include <string>
#include <utility>
#include <unordered_set>
#include <vector>

namespace py = pybind11;
using i64 = std::int64_t;

#ifndef ARCNAV_CORE_SOURCE_HASH
#define ARCNAV_CORE_SOURCE_HASH "unknown"
#endif

namespace {

constexpr double kPi = 3.141592653589793;  // == math.pi
constexpr double kTwoPi = 2.0 * kPi;       // == 2.0 * np.pi
const double kBelowPi = std::nextafter(kPi, 0.0);
constexpr double kInf = std::numeric_limits<double>::infinity();

// se2.wrap_angle: np.minimum(np.mod(a + pi, 2 pi) - pi, nextafter(pi, 0)); np.mod is Python's float %.
inline double wrap(double a) {
  double m = std::fmod(a + kPi, kTwoPi);
  if (m != 0.0) {
    if (m < 0.0) m += kTwoPi;
  } else {
    m = 0.0;
  }
  const double w = m - kPi;
  return w < kBelowPi ? w : kBelowPi;
}

template <typename T>
using carr = py::array_t<T, py::array::c_style | py::array::forcecast>;

template <typename T>
const T* ptr(const carr<T>& a) {
  return a.data();
}

template <typename T>
carr<T> get(const py::dict& d, const char* key) {
  if (!d.contains(key)) throw std::invalid_argument(std::string("missing array ") + key);
  return carr<T>::ensure(d[key]);
}

double getf(const py::dict& d, const char* key) {
  if (!d.contains(key)) throw std::invalid_argument(std::string("missing value ") + key);
  return d[key].cast<double>();
}

i64 geti(const py::dict& d, const char* key) {
  if (!d.contains(key)) throw std::invalid_argument(std::string("missing value ") + key);
  return d[key].cast<i64>();
}

// int64 key (>= 0) -> double, open addressing with linear probing (the Python search's dict).
class KeyMap {
 public:
  explicit KeyMap(std::size_t cap = 1 << 14) { reset(cap); }
  // pointer to the value of `k`, or nullptr
  double* find(i64 k) {
    std::size_t i = slot(k);
    while (true) {
      const i64 kk = keys_[i];
      if (kk == k) return &vals_[i];
      if (kk < 0) return nullptr;
      i = (i + 1) & mask_;
    }
  }
  void set(i64 k, double v) {
    if (2 * (size_ + 1) > keys_.size()) grow();
    std::size_t i = slot(k);
    while (true) {
      const i64 kk = keys_[i];
      if (kk == k) {
        vals_[i] = v;
        return;
      }
      if (kk < 0) {
        keys_[i] = k;
        vals_[i] = v;
        ++size_;
        return;
      }
      i = (i + 1) & mask_;
    }
  }
  std::size_t size() const { return size_; }

 private:
  std::vector<i64> keys_;
  std::vector<double> vals_;
  std::size_t mask_ = 0, size_ = 0;
  void reset(std::size_t cap) {
    std::size_t c = 16;
    while (c < cap) c <<= 1;
    keys_.assign(c, -1);
    vals_.assign(c, 0.0);
    mask_ = c - 1;
    size_ = 0;
  }
  std::size_t slot(i64 k) const {
    std::uint64_t z = static_cast<std::uint64_t>(k) + 0x9E3779B97F4A7C15ULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return static_cast<std::size_t>(z ^ (z >> 31)) & mask_;
  }
  void grow() {
    std::vector<i64> ok = std::move(keys_);
    std::vector<double> ov = std::move(vals_);
    reset(ok.size() * 2);
    for (std::size_t i = 0; i < ok.size(); ++i)
      if (ok[i] >= 0) set(ok[i], ov[i]);
  }
};

// The padded distance field and the successors' disc covers (collision/search.py SearchChecker).
struct Discs {
  carr<float> field_a;
  const float* f = nullptr;
  i64 W = 0, H = 0;
  double ox = 0, oy = 0, inv_h = 0, h = 0;
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // the unpadded field: poses outside are blocked
  int n = 0;                               // footprints
  carr<double> cx_a, cy_a, r_a, bx_a, by_a, thr_a;
  carr<i64> starts_a;  // (n + 1,)
  const double *cx = nullptr, *cy = nullptr, *r = nullptr;  // disc centres in sub-cell units, radii + slack
  const double *bx = nullptr, *by = nullptr, *thr = nullptr;  // per footprint: bounding point (sub-cells), fast threshold (m)
  const i64* starts = nullptr;
  double thr_all = 0;  // fast threshold at the pose itself
  carr<double> gx_a, gy_a, gthr_a;  // per disc group (core.py discs_spec): bounding point (sub-cells), threshold (m)
  carr<i64> gstart_a, fgroup_a;      // group g's discs gstart[g]..gstart[g+1]; footprint k's groups fgroup[k]..fgroup[k+1]
  const double *gx = nullptr, *gy = nullptr, *gthr = nullptr;
  const i64 *gstart = nullptr, *fgroup = nullptr;

  void load(const py::dict& d) {
    field_a = get<float>(d, "field");
    if (field_a.ndim() != 2) throw std::invalid_argument("field must be 2-D");
    H = field_a.shape(0);
    W = field_a.shape(1);
    f = ptr(field_a);
    ox = getf(d, "ox");
    oy = getf(d, "oy");
    inv_h = getf(d, "inv_h");
    h = getf(d, "h");
    x0 = getf(d, "x0");
    y0 = getf(d, "y0");
    x1 = getf(d, "x1");
    y1 = getf(d, "y1");
    cx_a = get<double>(d, "cx");
    cy_a = get<double>(d, "cy");
    r_a = get<double>(d, "radii");
    starts_a = get<i64>(d, "starts");
    bx_a = get<double>(d, "bx");
    by_a = get<double>(d, "by");
    thr_a = get<double>(d, "thr");
    thr_all = getf(d, "thr_all");
    cx = ptr(cx_a);
    cy = ptr(cy_a);
    r = ptr(r_a);
    starts = ptr(starts_a);
    bx = ptr(bx_a);
    by = ptr(by_a);
    thr = ptr(thr_a);
    n = static_cast<int>(starts_a.shape(0)) - 1;
    if (n < 1 || bx_a.shape(0) != n || by_a.shape(0) != n || thr_a.shape(0) != n)
      throw std::invalid_argument("disc arrays do not match the footprints");
    if (starts[n] != cx_a.shape(0) || cy_a.shape(0) != cx_a.shape(0) || r_a.shape(0) != cx_a.shape(0))
      throw std::invalid_argument("disc arrays differ in length");
    gx_a = get<double>(d, "gx");
    gy_a = get<double>(d, "gy");
    gthr_a = get<double>(d, "gthr");
    gstart_a = get<i64>(d, "gstart");
    fgroup_a = get<i64>(d, "fgroup");
    gx = ptr(gx_a);
    gy = ptr(gy_a);
    gthr = ptr(gthr_a);
    gstart = ptr(gstart_a);
    fgroup = ptr(fgroup_a);
    const i64 ng = gx_a.shape(0);
    if (gy_a.shape(0) != ng || gthr_a.shape(0) != ng || gstart_a.shape(0) != ng + 1 || fgroup_a.shape(0) != n + 1)
      throw std::invalid_argument("disc group arrays do not match");
    if (fgroup[0] != 0 || fgroup[n] != ng || gstart[0] != 0 || gstart[ng] != starts[n])
      throw std::invalid_argument("disc groups do not cover the discs");
    for (int k = 0; k < n; ++k) {
      if (fgroup[k] > fgroup[k + 1] || gstart[fgroup[k]] != starts[k] || gstart[fgroup[k + 1]] != starts[k + 1])
        throw std::invalid_argument("disc groups cross a footprint's discs");
    }
    for (i64 g = 0; g < ng; ++g)
      if (gstart[g] > gstart[g + 1]) throw std::invalid_argument("disc group starts must not decrease");
  }

  inline bool inside(double x, double y) const { return x0 <= x && x < x1 && y0 <= y && y < y1; }

  inline double at_cells(double u, double v) const {
    i64 c = static_cast<i64>(u), rr = static_cast<i64>(v);
    c = c < 0 ? 0 : (c >= W ? W - 1 : c);
    rr = rr < 0 ? 0 : (rr >= H ? H - 1 : rr);
    return static_cast<double>(f[rr * W + c]);
  }

  // Footprint k from a pose given by its sub-cell coordinates (u, v) and (c, s) of its heading:
  // -1 when it collides, else the least (field - radius) over its discs; `need` (>= 0): once every
  // disc is known to clear by `need` the exact minimum is not needed (returns `need` or more).
  inline double clearance(int k, double u, double v, double c, double s, double need) const {
    const double fb = at_cells((u + c * bx[k]) - s * by[k], (v + s * bx[k]) + c * by[k]);
    if (fb - thr[k] >= need) return fb - thr[k];
    double m = kInf;
    for (i64 g = fgroup[k], ge = fgroup[k + 1]; g < ge; ++g) {
      // a group whose bound clears `need` adds that bound (>= need): the minimum below `need` is the discs'
      const double lb = at_cells((u + c * gx[g]) - s * gy[g], (v + s * gx[g]) + c * gy[g]) - gthr[g];
      if (lb >= need) {
        if (lb < m) m = lb;
        continue;
      }
      for (i64 i = gstart[g], e = gstart[g + 1]; i < e; ++i) {
        const i64 ci = static_cast<i64>((u + c * cx[i]) - s * cy[i]);
        const i64 ri = static_cast<i64>((v + s * cx[i]) + c * cy[i]);
        const double d = static_cast<double>(f[ri * W + ci]) - r[i];
        if (d < 0.0) return -1.0;
        if (d < m) m = d;
      }
    }
    return m;
  }
};

// The corridor distance's bilinear table (planning/heuristics.py Heuristic._distance_xy).
struct Corridor {
  carr<double> corners_a;
  const double* q = nullptr;
  i64 cw = 0;
  double u0 = 0, v0 = 0, inv_cell = 0, hi_u = 0, hi_v = 0, slack = 0, inv_step = 0;

  void load(const py::dict& d) {
    corners_a = get<double>(d, "corners");
    q = ptr(corners_a);
    cw = geti(d, "corner_w");
    u0 = getf(d, "u0");
    v0 = getf(d, "v0");
    inv_cell = getf(d, "inv_cell");
    hi_u = getf(d, "hi_u");
    hi_v = getf(d, "hi_v");
    slack = getf(d, "slack_m");
    inv_step = getf(d, "inv_step");
  }
  // cycles: max(distance - slack, 0) / step
  inline double cycles(double x, double y) const {
    double v = (y - v0) * inv_cell;
    double u = (x - u0) * inv_cell;
    v = std::min(std::max(v, 0.0), hi_v);
    u = std::min(std::max(u, 0.0), hi_u);
    const i64 r = static_cast<i64>(v), c = static_cast<i64>(u);
    const double fr = v - static_cast<double>(r), fc = u - static_cast<double>(c);
    const double* e = q + 4 * (r * cw + c);
    const double top = e[0] + fc * e[1];
    const double bottom = e[2] + fc * e[3];
    const double dist = top + fr * (bottom - top);
    const double dd = dist - slack;
    return (dd > 0.0 ? dd : 0.0) * inv_step;
  }
};

// The motion table's look-up (planning/motion_table.py MotionTable.cycles).
struct Motion {
  bool on = false;
  bool any = false;  // any goal heading: the 2-D table of the goal's position in the robot frame
  carr<float> pose_a, any_a;
  const float *tp = nullptr, *ta = nullptr;
  i64 N = 0, K = 0, B = 0;
  double inv_cell = 0, inv_bin = 0, half_bin = 0, dir_change = 0, tol_cycles = 0;
  double gx = 0, gy = 0;
  std::vector<double> gc, gs, gth;  // per heading offset: cos, sin, heading of the rotated goal

  void load(const py::dict& d) {
    on = d.contains("motion") && !d["motion"].is_none();
    if (!on) return;
    py::dict m = d["motion"].cast<py::dict>();
    any = m["any_heading"].cast<bool>();
    N = geti(m, "n");
    K = geti(m, "k");
    B = geti(m, "bins");
    inv_cell = getf(m, "inv_cell");
    inv_bin = getf(m, "inv_bin");
    half_bin = getf(m, "half_bin");
    dir_change = getf(m, "dir_change");
    tol_cycles = getf(m, "tol_cycles");
    gx = getf(m, "gx");
    gy = getf(m, "gy");
    if (any) {
      any_a = get<float>(m, "table");
      ta = ptr(any_a);
      if (any_a.ndim() != 3 || any_a.shape(0) != 2 || any_a.shape(1) != N || any_a.shape(2) != N)
        throw std::invalid_argument("any-heading motion table must be (2, n, n)");
    } else {
      pose_a = get<float>(m, "table");
      tp = ptr(pose_a);
      if (pose_a.ndim() != 4 || pose_a.shape(0) != 2 || pose_a.shape(1) != B || pose_a.shape(2) != N ||
          pose_a.shape(3) != N)
        throw std::invalid_argument("motion table must be (2, bins, n, n)");
      auto c = get<double>(m, "goal_cos"), s = get<double>(m, "goal_sin"), t = get<double>(m, "goal_theta");
      gc.assign(c.data(), c.data() + c.shape(0));
      gs.assign(s.data(), s.data() + s.shape(0));
      gth.assign(t.data(), t.data() + t.shape(0));
    }
  }

  inline i64 cell(double a) const { return static_cast<i64>(std::floor(a * inv_cell + 0.5)) + K; }

  // bilinear between the four cell centres around (x, y) of an (N, N) plane; NaN outside the window;
  // a corner that no cycle reaches (inf) makes it the nearest cell's value
  inline double lerp(const float* plane, double x, double y) const {
    const double gx_ = x * inv_cell + static_cast<double>(K), gy_ = y * inv_cell + static_cast<double>(K);
    const double fx = std::floor(gx_), fy = std::floor(gy_);
    const i64 ix = static_cast<i64>(fx), iy = static_cast<i64>(fy);
    if (ix < 0 || ix + 1 >= N || iy < 0 || iy + 1 >= N) return std::numeric_limits<double>::quiet_NaN();
    const double tx = gx_ - fx, ty = gy_ - fy;
    const float* r0 = plane + iy * N + ix;
    const double v00 = r0[0], v01 = r0[1], v10 = r0[N], v11 = r0[N + 1];
    if (std::isinf(v00) || std::isinf(v01) || std::isinf(v10) || std::isinf(v11)) {
      const i64 jx = tx < 0.5 ? 0 : 1, jy = ty < 0.5 ? 0 : 1;
      return static_cast<double>(r0[jy * N + jx]);
    }
    const double top = v00 + tx * (v01 - v00);
    const double bottom = v10 + tx * (v11 - v10);
    return top + ty * (bottom - top);
  }

  // the table's value (cycles) of a pose reached by a cycle of direction `bwd`, 0 outside the window;
  // (ct, st): cos and sin of the pose's heading (the any-heading table needs the robot frame)
  inline double cycles(double x, double y, double th, double ct, double st, int bwd) const {
    const double dx = x - gx, dy = y - gy;
    double best = kInf;
    if (any) {
      // the goal's position in the robot frame
      const double u = ct * (-dx) + st * (-dy);
      const double v = -st * (-dx) + ct * (-dy);
      const double f0 = lerp(ta, u, v) , f1 = lerp(ta + N * N, u, v);
      if (std::isnan(f0)) return 0.0;
      const double a0 = f0 + (bwd == 1 ? dir_change : 0.0);
      const double a1 = f1 + (bwd == 0 ? dir_change : 0.0);
      best = a0 < a1 ? a0 : a1;
    } else {
      const std::size_t nk = gc.size();
      for (std::size_t k = 0; k < nk; ++k) {
        const double rx = gc[k] * dx + gs[k] * dy;
        const double ry = -gs[k] * dx + gc[k] * dy;
        const double rth = wrap(th - gth[k]);
        const i64 ib = static_cast<i64>(std::floor((rth + kPi) * inv_bin + 0.5)) % B;
        const float* plane = tp + ib * N * N;
        const double f0 = lerp(plane, rx, ry), f1 = lerp(plane + B * N * N, rx, ry);
        if (std::isnan(f0)) return 0.0;
        const double a0 = f0 + (bwd == 1 ? dir_change : 0.0);
        const double a1 = f1 + (bwd == 0 ? dir_change : 0.0);
        const double f = a0 < a1 ? a0 : a1;
        if (f < best) best = f;
      }
    }
    const double v = best - tol_cycles;
    return v > 0.0 ? v : 0.0;
  }
};

struct Node {
  double x, y, th, g;
  i64 key;
  std::int32_t parent;
  std::int16_t succ;
  std::int8_t bwd;
};

enum Event : int { kSolved = 0, kTick = 1, kConnect = 2, kCurve = 3, kExhausted = 4, kStartBlocked = 5 };
enum Phase : int { kPop = 0, kAfterTick = 1, kAfterConnect = 2, kAfterCurve = 3, kDone = 4 };

class LatticeCore {
 public:
  explicit LatticeCore(const py::dict& spec) {
    discs_.load(spec["discs"].cast<py::dict>());
    corridor_.load(spec["corridor"].cast<py::dict>());
    motion_.load(spec);
    auto dx = get<double>(spec, "dx"), dy = get<double>(spec, "dy"), dth = get<double>(spec, "dth");
    auto cost = get<double>(spec, "cost"), a3 = get<double>(spec, "a3");
    auto bwd = get<std::int8_t>(spec, "bwd");
    n_ = static_cast<int>(dx.shape(0));
    if (n_ != discs_.n || dy.shape(0) != n_ || dth.shape(0) != n_ || cost.shape(0) != n_ || a3.shape(0) != n_ ||
        bwd.shape(0) != n_)
      throw std::invalid_argument("successor arrays do not match the footprints");
    dx_.assign(dx.data(), dx.data() + n_);
    dy_.assign(dy.data(), dy.data() + n_);
    dth_.assign(dth.data(), dth.data() + n_);
    cost_.assign(cost.data(), cost.data() + n_);
    a3_.assign(a3.data(), a3.data() + n_);
    bwd_.assign(bwd.data(), bwd.data() + n_);
    cdth_.resize(n_);
    sdth_.resize(n_);
    for (int i = 0; i < n_; ++i) {
      cdth_[i] = std::cos(dth_[i]);
      sdth_[i] = std::sin(dth_[i]);
    }
    w_ = getf(spec, "weight");
    steer_w_ = getf(spec, "steer_per_deg");
    dir_change_ = getf(spec, "dir_change");
    clear_w_ = getf(spec, "clearance_cost");
    clear_m_ = getf(spec, "clearance_m");
    // closed set
    kox_ = getf(spec, "key_ox");
    koy_ = getf(spec, "key_oy");
    kinv_cell_ = getf(spec, "key_inv_cell");
    kinv_bin_ = getf(spec, "key_inv_bin");
    kbins_ = geti(spec, "key_bins");
    kwidth_ = geti(spec, "key_width");
    // goal
    gx_ = getf(spec, "gx");
    gy_ = getf(spec, "gy");
    gth_ = getf(spec, "gth");
    tol2_ = getf(spec, "tol2");
    theta_free_ = spec["theta_free"].cast<bool>();
    tol_theta_ = getf(spec, "tol_theta");
    reach2_ = getf(spec, "reach2");
    curve_on_ = spec["curve_on"].cast<bool>();
    curve_window_ = getf(spec, "curve_window");
    record_tree_ = spec["record_tree"].cast<bool>();
    const double sx = getf(spec, "sx"), sy = getf(spec, "sy"), sth = getf(spec, "sth");
    const i64 k0 = key(sx, sy, sth);
    nodes_.push_back(Node{sx, sy, sth, 0.0, k0, -1, -1, -1});
    best_.set(k0, 0.0);
    const double h0 = heuristic(sx, sy, sth, std::cos(sth), std::sin(sth), -1);
    heap_.push({w_ * h0, 0});
  }

  // Run until the next event: (code, node). kSolved: node reached the goal; kTick: 64 expansions
  // done (node popped); kConnect / kCurve: the popped node is near the goal, try the connection, then
  // call run() again to go on with it; kExhausted; kStartBlocked: no free cycle from the start.
  std::pair<int, i64> run() {
    std::pair<int, i64> ev{kTick, -1};
    while (true) {
      switch (phase_) {
        case kPop: {
          if (heap_.empty()) {
            phase_ = kDone;
            return {kExhausted, -1};
          }
          const auto top = heap_.top();
          heap_.pop();
          const i64 n = top.second;
          const Node& nd = nodes_[static_cast<std::size_t>(n)];
          double* b = best_.find(nd.key);
          if (b != nullptr && *b == kClosed) continue;
          best_.set(nd.key, kClosed);
          ++expansions_;
          cur_ = n;
          if ((expansions_ & 63) == 0) {
            phase_ = kAfterTick;
            return {kTick, n};
          }
          phase_ = kAfterTick;
          break;
        }
        case kAfterTick: {
          const Node& nd = nodes_[static_cast<std::size_t>(cur_)];
          const double ddx = nd.x - gx_, ddy = nd.y - gy_;
          d2_ = ddx * ddx + ddy * ddy;
          phase_ = kAfterConnect;
          if (d2_ < reach2_) return {kConnect, cur_};
          break;
        }
        case kAfterConnect: {
          if (curve_on_) {
            dist_ = std::sqrt(d2_);
            if (dist_ < curve_window_ && expansions_ >= next_curve_) {
              phase_ = kAfterCurve;
              return {kCurve, cur_};
            }
          }
          if (expand_and_stop(ev)) return ev;
          break;
        }
        case kAfterCurve: {
          // (the attempt failed) the next one after a while, longer after every failure: a curve that
          // whole cycles cannot track is usually untrackable from the neighbours too
          const i64 step = static_cast<i64>(32.0 * dist_ / curve_window_);
          next_curve_ = expansions_ + (step > 1 ? step : 1) * (i64{1} << (curve_fails_ < 6 ? curve_fails_ : 6));
          ++curve_fails_;
          if (expand_and_stop(ev)) return ev;
          break;
        }
        default:
          throw std::runtime_error("the search has ended");
      }
    }
  }

  // successor indices from the start to node n
  py::array_t<i64> controls_to(i64 n) const {
    std::vector<i64> out;
    while (n > 0) {
      const Node& nd = nodes_[static_cast<std::size_t>(n)];
      out.push_back(nd.succ);
      n = nd.parent;
    }
    std::reverse(out.begin(), out.end());
    py::array_t<i64> a(static_cast<py::ssize_t>(out.size()));
    std::copy(out.begin(), out.end(), a.mutable_data());
    return a;
  }

  py::tuple node(i64 n) const {
    const Node& nd = nodes_.at(static_cast<std::size_t>(n));
    return py::make_tuple(nd.x, nd.y, nd.th, nd.g, nd.parent, nd.succ, nd.bwd);
  }

  py::array_t<double> tree() const {
    py::array_t<double> a({static_cast<py::ssize_t>(tree_.size() / 4), static_cast<py::ssize_t>(2),
                           static_cast<py::ssize_t>(2)});
    std::copy(tree_.begin(), tree_.end(), a.mutable_data());
    return a;
  }

  i64 expansions() const { return expansions_; }
  i64 n_nodes() const { return static_cast<i64>(nodes_.size()); }
  double heuristic_of(double x, double y, double th, int bwd) const {
    return heuristic(x, y, th, std::cos(th), std::sin(th), bwd);
  }

 private:
  static constexpr double kClosed = -1.0;
  Discs discs_;
  Corridor corridor_;
  Motion motion_;
  int n_ = 0;
  std::vector<double> dx_, dy_, dth_, cost_, a3_, cdth_, sdth_;
  std::vector<std::int8_t> bwd_;
  double w_ = 1.5, steer_w_ = 0, dir_change_ = 0, clear_w_ = 0, clear_m_ = 0;
  double kox_ = 0, koy_ = 0, kinv_cell_ = 0, kinv_bin_ = 0;
  i64 kbins_ = 0, kwidth_ = 0;
  double gx_ = 0, gy_ = 0, gth_ = 0, tol2_ = 0, tol_theta_ = 0, reach2_ = 0, curve_window_ = 0;
  bool theta_free_ = true, curve_on_ = false, record_tree_ = false;
  std::vector<Node> nodes_;
  KeyMap best_;
  std::priority_queue<std::pair<double, i64>, std::vector<std::pair<double, i64>>, std::greater<>> heap_;
  i64 expansions_ = 0, next_curve_ = 0, cur_ = -1, curve_fails_ = 0;
  double d2_ = 0, dist_ = 0;
  int phase_ = kPop;
  std::vector<double> tree_;
  // per-expansion scratch
  std::vector<double> pen_;
  std::vector<int> free_;

  inline i64 key(double x, double y, double th) const {
    const i64 ix = static_cast<i64>((x - kox_) * kinv_cell_);
    const i64 iy = static_cast<i64>((y - koy_) * kinv_cell_);
    const i64 ib = static_cast<i64>((th + kPi) * kinv_bin_) % kbins_;
    return (iy * kwidth_ + ix) * kbins_ + ib;
  }

  inline double heuristic(double x, double y, double th, double ct, double st, int bwd) const {
    const double hc = corridor_.cycles(x, y);
    if (!motion_.on) return hc;
    const double hm = motion_.cycles(x, y, th, ct, st, bwd);
    return hm > hc ? hm : hc;
  }

  inline double penalty(double m) const {
    if (m >= clear_m_) return 0.0;
    const double t = 1.0 - m / clear_m_;
    return clear_w_ * t * t;
  }

  // Expand the popped node; true (with the event in `ev`) when that ends the search, else on to the next pop.
  bool expand_and_stop(std::pair<int, i64>& ev) {
    const i64 solved = expand(cur_);
    if (solved == -2 || solved >= 0) {
      phase_ = kDone;
      ev = solved == -2 ? std::pair<int, i64>{kStartBlocked, cur_} : std::pair<int, i64>{kSolved, solved};
      return true;
    }
    phase_ = kPop;
    return false;
  }

  // Expand node n: -2 when n is the start and no cycle is free, the index of a successor node
  // within the goal tolerance, else -1.
  i64 expand(i64 n) {
    const Node nd = nodes_[static_cast<std::size_t>(n)];
    const double x = nd.x, y = nd.y, th = nd.th;
    free_.clear();
    pen_.clear();
    if (discs_.inside(x, y)) {
      const double c = std::cos(th), s = std::sin(th);
      const double u = (x - discs_.ox) * discs_.inv_h, v = (y - discs_.oy) * discs_.inv_h;
      const bool cost_on = clear_w_ > 0.0;
      const double need = cost_on ? clear_m_ : 0.0;
      const double f0 = discs_.at_cells(u, v);
      if (f0 - discs_.thr_all >= need) {
        for (int i = 0; i < n_; ++i) {
          free_.push_back(i);
          pen_.push_back(0.0);
        }
      } else {
        for (int i = 0; i < n_; ++i) {
          const double m = discs_.clearance(i, u, v, c, s, need);
          if (m < 0.0) continue;
          free_.push_back(i);
          pen_.push_back(cost_on ? penalty(m) : 0.0);
        }
      }
    }
    if (free_.empty()) return n == 0 ? -2 : -1;
    const double c = std::cos(th), s = std::sin(th);
    const int i_n = nd.succ;
    const bool has_prev = i_n >= 0;
    const double a3_n = has_prev ? a3_[i_n] : 0.0;
    for (std::size_t j = 0; j < free_.size(); ++j) {
      const int i = free_[j];
      const double sx = (x + c * dx_[i]) - s * dy_[i];
      const double sy = (y + s * dx_[i]) + c * dy_[i];
      const double sth = wrap(th + dth_[i]);
      const i64 k = key(sx, sy, sth);
      const int b = bwd_[i];
      double g2 = nd.g + cost_[i];
      if (has_prev) g2 += steer_w_ * std::fabs(a3_[i] - a3_n);
      if (nd.bwd >= 0 && b != nd.bwd) g2 += dir_change_;
      g2 += pen_[j];
      double* old = best_.find(k);
      if (old != nullptr && (*old == kClosed || g2 >= *old)) continue;
      best_.set(k, g2);
      const i64 m = static_cast<i64>(nodes_.size());
      nodes_.push_back(Node{sx, sy, sth, g2, k, static_cast<std::int32_t>(n), static_cast<std::int16_t>(i),
                            static_cast<std::int8_t>(b)});
      if (record_tree_) {
        tree_.push_back(x);
        tree_.push_back(y);
        tree_.push_back(sx);
        tree_.push_back(sy);
      }
      const double ddx = sx - gx_, ddy = sy - gy_;
      if (ddx * ddx + ddy * ddy <= tol2_ && (theta_free_ || std::fabs(wrap(sth - gth_)) <= tol_theta_)) return m;
      // the successor's heading: cos/sin by the angle sum (no trig per successor, the same in the reference)
      const double ct = c * cdth_[i] - s * sdth_[i];
      const double st = s * cdth_[i] + c * sdth_[i];
      const double h = heuristic(sx, sy, sth, ct, st, b);
      heap_.push({g2 + w_ * h, m});
    }
    return -1;
  }
};

// The goal flood's batched check (collision/search.py SearchChecker.check_each): footprint k at
// poses[..., k, :]; cos/sin of every pose's heading are given (numpy computed them for the reference).
py::array_t<bool> check_each(const py::dict& discs_spec, const carr<double>& poses, const carr<double>& cs) {
  Discs d;
  d.load(discs_spec);
  if (poses.ndim() != 3 || poses.shape(1) != d.n || poses.shape(2) != 3)
    throw std::invalid_argument("poses must be (k, n, 3)");
  if (cs.ndim() != 3 || cs.shape(0) != poses.shape(0) || cs.shape(1) != d.n || cs.shape(2) != 2)
    throw std::invalid_argument("cos/sin must be (k, n, 2)");
  const i64 K = poses.shape(0);
  py::array_t<bool> out({static_cast<py::ssize_t>(K), static_cast<py::ssize_t>(d.n)});
  bool* o = out.mutable_data();
  const double* P = poses.data();
  const double* C = cs.data();
  for (i64 a = 0; a < K; ++a) {
    for (int k = 0; k < d.n; ++k) {
      const double* p = P + (a * d.n + k) * 3;
      const double c = C[(a * d.n + k) * 2], s = C[(a * d.n + k) * 2 + 1];
      bool ok = d.inside(p[0], p[1]);
      if (ok) {
        const double u = (p[0] - d.ox) * d.inv_h, v = (p[1] - d.oy) * d.inv_h;
        ok = d.clearance(k, u, v, c, s, 0.0) >= 0.0;
      }
      o[a * d.n + k] = ok;
    }
  }
  return out;
}

// The goal flood (planning/lattice.py GoalFlood), compiled: the same batches in the same order. A frontier
// of pose batches (a stack: the last batch first, `batch` poses at a time, the rest pushed back), each pose's
// predecessors p * d_i^-1 checked with footprint i (the discs' verdict), the free ones added when their
// closed-set key (cell x heading bin) is new. Only whether and when the flood closes reaches the search.
class GoalFloodCore {
 public:
  GoalFloodCore(const py::dict& discs, const carr<double>& inv, const py::dict& keys, const carr<double>& seeds) {
    discs_.load(discs);
    if (inv.ndim() != 2 || inv.shape(0) != discs_.n || inv.shape(1) != 3)
      throw std::invalid_argument("inverse displacements must be (n, 3), one per footprint");
    inv_.assign(inv.data(), inv.data() + inv.size());
    ox_ = getf(keys, "ox");
    oy_ = getf(keys, "oy");
    inv_cell_ = getf(keys, "inv_cell");
    inv_bin_ = getf(keys, "inv_bin");
    bins_ = geti(keys, "bins");
    width_ = geti(keys, "width");
    if (bins_ < 1 || width_ < 1) throw std::invalid_argument("bad closed-set parameters");
    if (seeds.ndim() != 2 || seeds.shape(1) != 3) throw std::invalid_argument("seeds must be (k, 3)");
    add(std::vector<double>(seeds.data(), seeds.data() + seeds.size()));
  }

  bool step(i64 n_poses, i64 batch) {
    if (batch < 1) throw std::invalid_argument("batch must be positive");
    const int n = discs_.n;
    i64 done = 0;
    std::vector<double> pred;
    while (!frontier_.empty() && done < n_poses) {
      std::vector<double> P = std::move(frontier_.back());
      frontier_.pop_back();
      const i64 k = static_cast<i64>(P.size() / 3);
      if (k > batch) {
        frontier_.emplace_back(P.begin() + 3 * batch, P.end());
        P.resize(static_cast<std::size_t>(3 * batch));
      }
      const i64 m = std::min(k, batch);
      done += m;
      pred.clear();
      for (i64 a = 0; a < m; ++a) {
        const double x = P[3 * a], y = P[3 * a + 1], th = P[3 * a + 2];
        const double c = std::cos(th), s = std::sin(th);   // se2.compose: the cos/sin of the first pose
        for (int i = 0; i < n; ++i) {
          const double* d = &inv_[3 * static_cast<std::size_t>(i)];
          const double px = x + c * d[0] - s * d[1];
          const double py = y + s * d[0] + c * d[1];
          const double pth = wrap(th + d[2]);
          if (!discs_.inside(px, py)) continue;
          const double pc = std::cos(pth), ps = std::sin(pth);
          const double u = (px - discs_.ox) * discs_.inv_h, v = (py - discs_.oy) * discs_.inv_h;
          if (discs_.clearance(i, u, v, pc, ps, 0.0) < 0.0) continue;
          pred.push_back(px);
          pred.push_back(py);
          pred.push_back(pth);
        }
      }
      if (!pred.empty()) add(pred);
    }
    expansions_ += done;
    return frontier_.empty();
  }

  bool near(double x, double y, double th) const {
    // planning/lattice.py GoalFlood.near: the pose's cell x bin or one next to it
    const double w = wrap(th);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int db = -1; db <= 1; ++db)
          if (seen_.count(key(x + dx / inv_cell_, y + dy / inv_cell_, w + db / inv_bin_))) return true;
    return false;
  }

  bool closed() const { return frontier_.empty(); }
  i64 reached() const { return static_cast<i64>(seen_.size()); }
  i64 expansions() const { return expansions_; }

 private:
  Discs discs_;
  std::vector<double> inv_;
  double ox_ = 0, oy_ = 0, inv_cell_ = 0, inv_bin_ = 0;
  i64 bins_ = 1, width_ = 1, expansions_ = 0;
  std::unordered_set<i64> seen_;
  std::vector<std::vector<double>> frontier_;

  // planning/lattice.py _ClosedSet.keys (numpy's astype truncates toward zero, Python's % is non-negative)
  i64 key(double x, double y, double th) const {
    const i64 ix = static_cast<i64>((x - ox_) * inv_cell_);
    const i64 iy = static_cast<i64>((y - oy_) * inv_cell_);
    i64 ib = static_cast<i64>((th + kPi) * inv_bin_) % bins_;
    if (ib < 0) ib += bins_;
    return (iy * width_ + ix) * bins_ + ib;
  }

  void add(const std::vector<double>& P) {
    std::vector<double> fresh;
    for (std::size_t j = 0; j + 2 < P.size(); j += 3) {
      if (seen_.insert(key(P[j], P[j + 1], P[j + 2])).second) fresh.insert(fresh.end(), P.begin() + j, P.begin() + j + 3);
    }
    if (!fresh.empty()) frontier_.push_back(std::move(fresh));
  }
};

// The smoothing pass's two hot look-ups (planning/smooth.py), with the numpy code's arithmetic in its order.
//
// tail_scores: smooth._best_tail's scoring of one fine table. Poses P (K, 3) (the plan's poses from k0), the
// table's powers (>= M, A, 3): the pose after m cycles of A3 a from P[j] is compose(P[j], powers[m-1, a]); it
// is a candidate when it lies in the goal region, m <= m_max[j], and its total head[j] + m cyc[a] + junction[j,
// a] is below cost0 - 1e-9. Returned in np.nonzero's order (j, then m, then a): totals, j, m (1-based), a.
py::tuple tail_scores(const carr<double>& P, const carr<double>& powers, i64 M, const carr<i64>& m_max,
                      const carr<double>& head, const carr<double>& cyc, const carr<double>& junction,
                      const carr<double>& goal, double tol_xy, double tol_th, bool any_heading, double cost0) {
  if (P.ndim() != 2 || P.shape(1) != 3) throw std::invalid_argument("poses must be (k, 3)");
  if (powers.ndim() != 3 || powers.shape(2) != 3 || powers.shape(0) < M) throw std::invalid_argument("powers must be (>= m, a, 3)");
  const i64 K = P.shape(0), A = powers.shape(1);
  if (m_max.size() != K || head.size() != K || cyc.size() != A || junction.ndim() != 2 || junction.shape(0) != K ||
      junction.shape(1) != A || goal.size() != 3)
    throw std::invalid_argument("tail_scores: inconsistent shapes");
  const double *p = P.data(), *pw = powers.data(), *hd = head.data(), *cy = cyc.data(), *jn = junction.data();
  const i64* mm = m_max.data();
  const double gx = goal.data()[0], gy = goal.data()[1], gth = goal.data()[2];
  const double thr = cost0 - 1e-9;
  std::vector<double> tot;
  std::vector<i64> js, ms, as;
  for (i64 j = 0; j < K; ++j) {
    const double x = p[3 * j], y = p[3 * j + 1], th = p[3 * j + 2];
    const double c = std::cos(th), s = std::sin(th);
    for (i64 m = 0; m < M; ++m) {
      if (m + 1 > mm[j]) continue;
      const double* row = pw + 3 * (m * A);
      for (i64 a = 0; a < A; ++a) {
        const double* d = row + 3 * a;
        const double ex = (x + c * d[0]) - s * d[1];
        const double ey = (y + s * d[0]) + c * d[1];
        if (!(std::hypot(ex - gx, ey - gy) <= tol_xy)) continue;
        if (!any_heading && !(std::fabs(wrap(wrap(th + d[2]) - gth)) <= tol_th)) continue;
        const double t = (hd[j] + static_cast<double>(m + 1) * cy[a]) + jn[j * A + a];
        if (!(t < thr)) continue;
        tot.push_back(t);
        js.push_back(j);
        ms.push_back(m + 1);
        as.push_back(a);
      }
    }
  }
  auto arr_d = [](const std::vector<double>& v) { py::array_t<double> o(static_cast<py::ssize_t>(v.size())); std::copy(v.begin(), v.end(), o.mutable_data()); return o; };
  auto arr_i = [](const std::vector<i64>& v) { py::array_t<i64> o(static_cast<py::ssize_t>(v.size())); std::copy(v.begin(), v.end(), o.mutable_data()); return o; };
  return py::make_tuple(arr_d(tot), arr_i(js), arr_i(ms), arr_i(as));
}

// two_runs_pick: smooth._two_runs after its target is in the window's frame (rel): the ball query of the run
// grid's end positions (ballgrid.BallGrid's buckets over ends[:, :2]: sorted keys, their order, origin, 1 / cell,
// width, height), the end-error filter, the junction costs, and the cheapest (ties: the lowest flat index).
// Returns the flat index into (L, n, n), or -1 for none.
i64 two_runs_pick(const carr<i64>& keys, const carr<i64>& order, double x0, double y0,
                  double inv, i64 w, i64 h, const carr<double>& ends, const carr<double>& cost, const carr<double>& a3,
                  i64 n, const carr<double>& rel, double tol, double lever, bool has_prev, double prev, bool has_nxt,
                  double nxt, double wsteer) {
  const i64 N = keys.size();
  if (N == 0) return -1;
  if (order.size() != N || ends.size() != 3 * N || cost.size() != N || a3.size() != n ||
      rel.size() != 3)
    throw std::invalid_argument("two_runs_pick: inconsistent shapes");
  const double qx = rel.data()[0], qy = rel.data()[1], qth = rel.data()[2];
  const double* pt = ends.data();   // the ball grid's points are the ends' positions
  const i64 *ky = keys.data(), *od = order.data();
  const i64 c0 = std::max<i64>(0, static_cast<i64>(std::floor((qx - tol - x0) * inv)));
  const i64 c1 = std::min<i64>(w - 1, static_cast<i64>(std::floor((qx + tol - x0) * inv)));
  const i64 r0 = std::max<i64>(0, static_cast<i64>(std::floor((qy - tol - y0) * inv)));
  const i64 r1 = std::min<i64>(h - 1, static_cast<i64>(std::floor((qy + tol - y0) * inv)));
  if (c0 > c1 || r0 > r1) return -1;
  std::vector<i64> cand;
  for (i64 r = r0; r <= r1; ++r) {
    const i64 lo = std::lower_bound(ky, ky + N, r * w + c0) - ky;
    const i64 hi = std::upper_bound(ky, ky + N, r * w + c1) - ky;
    for (i64 i = lo; i < hi; ++i) {
      const i64 k = od[i];
      const double dx = pt[3 * k] - qx, dy = pt[3 * k + 1] - qy;
      if (dx * dx + dy * dy <= tol * tol) cand.push_back(k);
    }
  }
  std::sort(cand.begin(), cand.end());
  const double *E = ends.data(), *C = cost.data(), *g = a3.data();
  i64 best = -1;
  double best_c = 0.0;
  for (const i64 k : cand) {
    const double* e = E + 3 * k;
    const double err = std::hypot(e[0] - qx, e[1] - qy) + lever * std::fabs(wrap(e[2] - qth));
    if (!(err <= tol)) continue;
    const i64 ia = (k / n) % n, ib = k % n;
    double c = C[k];
    if (has_prev) c = c + wsteer * std::fabs(g[ia] - prev);
    if (has_nxt) c = c + wsteer * std::fabs(nxt - g[ib]);
    if (best < 0 || c < best_c) {
      best = k;
      best_c = c;
    }
  }
  if (best < 0 || !std::isfinite(best_c)) return -1;
  return best;
}

// The motion table: cost-to-go (cycles) to the goal at the origin, per first-cycle direction.
// State (d, bin, iy, ix) of a relative pose (x, y, theta) in the goal frame: ix = floor(x / cell + 0.5)
// + k, bin = floor((theta + pi) / bin_width + 0.5) mod bins (heading 0 at the centre of bin bins / 2).
// A backward Dijkstra from the goal state: a state reached with representative pose p extends to the
// pose q = p * D_i^-1 of every successor primitive i, at cost c_i plus the direction switch when
// cycle i's direction differs from the first cycle taken from p. Representative poses stay continuous
// (hybrid), so positions do not drift by the cells' rounding over many cycles.
py::array_t<float> build_motion_table(const carr<double>& disp, const carr<double>& cost, const carr<std::int8_t>& bwd,
                                      double dir_change, double cell_m, i64 k, i64 bins) {
  const i64 n = disp.shape(0);
  if (disp.ndim() != 2 || disp.shape(1) != 3 || cost.shape(0) != n || bwd.shape(0) != n)
    throw std::invalid_argument("disp (n, 3), cost (n,), bwd (n,)");
  if (!(cell_m > 0) || k < 1 || bins < 8) throw std::invalid_argument("cell_m > 0, k >= 1, bins >= 8");
  const i64 N = 2 * k + 1;
  const i64 per = bins * N * N;
  const i64 total = 2 * per;
  const double inv_cell = 1.0 / cell_m, inv_bin = static_cast<double>(bins) / kTwoPi;
  // inverse displacements
  std::vector<double> ix(n), iy(n), ith(n), ic(n);
  std::vector<int> ib(n);
  for (i64 i = 0; i < n; ++i) {
    const double x = disp.data()[3 * i], y = disp.data()[3 * i + 1], t = disp.data()[3 * i + 2];
    const double c = std::cos(t), s = std::sin(t);
    ix[i] = -(c * x + s * y);
    iy[i] = -(-s * x + c * y);
    ith[i] = wrap(-t);
    ic[i] = cost.data()[i];
    ib[i] = bwd.data()[i] ? 1 : 0;
  }
  std::vector<float> val(static_cast<std::size_t>(total), std::numeric_limits<float>::infinity());
  std::vector<float> rep(static_cast<std::size_t>(3 * total), 0.0f);
  std::vector<double> g(static_cast<std::size_t>(total), kInf);
  // A bucket queue (Dial's): buckets of width w no larger than the cheapest cycle, so a state in the bucket
  // being emptied can no longer be improved (any improvement comes from a state at least one cycle cheaper,
  // in an earlier bucket): the values are Dijkstra's exactly, at no heap's cost.
  double min_cost = kInf;
  for (i64 i = 0; i < n; ++i) min_cost = std::min(min_cost, ic[i]);
  if (!(min_cost > 0)) throw std::invalid_argument("cycle costs must be positive");
  const double w = 0.999 * min_cost;
  std::vector<std::vector<i64>> buckets(1);
  const i64 seed_cell = (bins / 2 * N + k) * N + k;
  for (int d = 0; d < 2; ++d) {
    const i64 s = d * per + seed_cell;
    g[static_cast<std::size_t>(s)] = 0.0;
    buckets[0].push_back(s);
  }
  for (std::size_t bi = 0; bi < buckets.size(); ++bi) {
    // (the bucket is only appended to by relaxations into later buckets: take it by value)
    std::vector<i64> items = std::move(buckets[bi]);
    for (std::size_t ii = 0; ii < items.size(); ++ii) {
      const i64 s = items[ii];
      const double v = g[static_cast<std::size_t>(s)];
      if (!(val[static_cast<std::size_t>(s)] == std::numeric_limits<float>::infinity())) continue;  // done
      if (static_cast<std::size_t>(v / w) != bi) continue;  // a stale entry: improved into an earlier bucket
      val[static_cast<std::size_t>(s)] = static_cast<float>(v);
      const int d_s = static_cast<int>(s / per);
      const double px = rep[3 * s], py = rep[3 * s + 1], pt = rep[3 * s + 2];
      const double c = std::cos(pt), sn = std::sin(pt);
      for (i64 i = 0; i < n; ++i) {
        const double qx = px + c * ix[i] - sn * iy[i];
        const double qy = py + sn * ix[i] + c * iy[i];
        const double qt = wrap(pt + ith[i]);
        const i64 cx = static_cast<i64>(std::floor(qx * inv_cell + 0.5)) + k;
        const i64 cy = static_cast<i64>(std::floor(qy * inv_cell + 0.5)) + k;
        if (cx < 0 || cx >= N || cy < 0 || cy >= N) continue;
        const i64 cb = static_cast<i64>(std::floor((qt + kPi) * inv_bin + 0.5)) % bins;
        const i64 t = ib[i] * per + (cb * N + cy) * N + cx;
        const double cand = v + ic[i] + (ib[i] != d_s ? dir_change : 0.0);
        if (cand < g[static_cast<std::size_t>(t)]) {
          g[static_cast<std::size_t>(t)] = cand;
          rep[3 * t] = static_cast<float>(qx);
          rep[3 * t + 1] = static_cast<float>(qy);
          rep[3 * t + 2] = static_cast<float>(qt);
          const std::size_t b = static_cast<std::size_t>(cand / w);
          if (b >= buckets.size()) buckets.resize(b + 1);
          buckets[b].push_back(t);
        }
      }
    }
  }
  py::array_t<float> out({static_cast<py::ssize_t>(2), static_cast<py::ssize_t>(bins), static_cast<py::ssize_t>(N),
                          static_cast<py::ssize_t>(N)});
  std::copy(val.begin(), val.end(), out.mutable_data());
  return out;
}

// The corridor heuristic's Dijkstra (arcnav/planning/gridgraph.py: Graph.dijkstra): distances from
// `source` over a graph of compressed rows, a binary heap with lazy deletion; nodes farther than `limit`
// (and unreached ones) get inf, as scipy.sparse.csgraph.dijkstra(limit=...) gives.
py::array_t<double> dijkstra_csr(const carr<i64>& indptr, const carr<i64>& indices, const carr<double>& weights,
                                 i64 source, double limit) {
  const i64 n = indptr.shape(0) - 1;
  if (n < 0 || indices.shape(0) != weights.shape(0) || (n > 0 && ptr(indptr)[n] != indices.shape(0)))
    throw std::invalid_argument("indptr (n + 1,), indices and weights (indptr[n],)");
  if (source < 0 || source >= n) throw std::out_of_range("source not a node of the graph");
  const i64* ip = ptr(indptr);
  const i64* ix = ptr(indices);
  const double* wt = ptr(weights);
  py::array_t<double> out(static_cast<py::ssize_t>(n));
  double* dist = out.mutable_data();
  std::fill(dist, dist + n, kInf);
  using Item = std::pair<double, i64>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> pq;
  dist[source] = 0.0;
  pq.emplace(0.0, source);
  {
    py::gil_scoped_release nogil;
    while (!pq.empty()) {
      const auto [d, u] = pq.top();
      pq.pop();
      if (d > limit) break;
      if (d > dist[u]) continue;
      for (i64 e = ip[u]; e < ip[u + 1]; ++e) {
        const i64 v = ix[e];
        const double nd = d + wt[e];
        if (nd < dist[v]) {
          dist[v] = nd;
          pq.emplace(nd, v);
        }
      }
    }
    for (i64 i = 0; i < n; ++i)
      if (dist[i] > limit) dist[i] = kInf;
  }
  return out;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "arcnav's compiled planner core (csrc/core.cpp)";
  m.attr("SOURCE_HASH") = ARCNAV_CORE_SOURCE_HASH;
  m.attr("SOLVED") = static_cast<int>(kSolved);
  m.attr("TICK") = static_cast<int>(kTick);
  m.attr("CONNECT") = static_cast<int>(kConnect);
  m.attr("CURVE") = static_cast<int>(kCurve);
  m.attr("EXHAUSTED") = static_cast<int>(kExhausted);
  m.attr("START_BLOCKED") = static_cast<int>(kStartBlocked);
  py::class_<LatticeCore>(m, "LatticeCore")
      .def(py::init<const py::dict&>(), py::arg("spec"))
      .def("run", &LatticeCore::run)
      .def("controls_to", &LatticeCore::controls_to)
      .def("node", &LatticeCore::node)
      .def("tree", &LatticeCore::tree)
      .def("heuristic_of", &LatticeCore::heuristic_of)
      .def_property_readonly("expansions", &LatticeCore::expansions)
      .def_property_readonly("n_nodes", &LatticeCore::n_nodes);
  py::class_<GoalFloodCore>(m, "GoalFlood")
      .def(py::init<const py::dict&, const carr<double>&, const py::dict&, const carr<double>&>(), py::arg("discs"),
           py::arg("inverse_displacements"), py::arg("keys"), py::arg("seeds"))
      .def("step", &GoalFloodCore::step, py::arg("n_poses"), py::arg("batch"))
      .def("near", &GoalFloodCore::near, py::arg("x"), py::arg("y"), py::arg("theta"))
      .def_property_readonly("closed", &GoalFloodCore::closed)
      .def_property_readonly("reached", &GoalFloodCore::reached)
      .def_property_readonly("expansions", &GoalFloodCore::expansions);
  m.def("tail_scores", &tail_scores, py::arg("poses"), py::arg("powers"), py::arg("m"), py::arg("m_max"), py::arg("head"),
        py::arg("cyc"), py::arg("junction"), py::arg("goal"), py::arg("tol_xy"), py::arg("tol_th"), py::arg("any_heading"),
        py::arg("cost0"));
  m.def("two_runs_pick", &two_runs_pick, py::arg("keys"), py::arg("order"), py::arg("x0"),
        py::arg("y0"), py::arg("inv"), py::arg("w"), py::arg("h"), py::arg("ends"), py::arg("cost"), py::arg("a3"),
        py::arg("n"), py::arg("rel"), py::arg("tol"), py::arg("lever"), py::arg("has_prev"), py::arg("prev"),
        py::arg("has_nxt"), py::arg("nxt"), py::arg("wsteer"));
  m.def("check_each", &check_each, py::arg("discs"), py::arg("poses"), py::arg("cos_sin"));
  m.def("build_motion_table", &build_motion_table, py::arg("disp"), py::arg("cost"), py::arg("bwd"),
        py::arg("dir_change"), py::arg("cell_m"), py::arg("k"), py::arg("bins"));
  m.def("dijkstra_csr", &dijkstra_csr, py::arg("indptr"), py::arg("indices"), py::arg("weights"), py::arg("source"),
        py::arg("limit"));
}
