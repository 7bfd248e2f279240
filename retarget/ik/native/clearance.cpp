// The self-collision check of a whole trajectory (retarget.quality.capsule_check): the clearance
// of capsule pairs on every row, rows looped here.
//
// Each capsule is a segment fixed on a link (a registered frame of the Kinematics) plus a radius.
// Per row: the placements once (Kinematics::forward), each capsule's axis as a world centre and
// half axis (c = p + R m, h = R (e1 − e0) / 2), then for every pair
//   1. broad phase: the bounding spheres (radius |h| + r) stand `within` apart -> not evaluated,
//      and not tested again on the rows after until the two centres could have closed that gap
//      (each link's centre's path length over the rows, summed for the pair);
//   2. narrow phase: the closest points of the two axes c ± h (Ericson, Real-Time Collision
//      Detection 5.1.9, on s, t in [−1, 1], in the operation order of the numpy reference
//      capsule_axis_distances), less both radii.
// A clearance below `within` is returned, pair-major (each pair's rows in time order). Where it is
// also below the pair's contact threshold (`below`) and both links have a support table
// (retarget/quality/support_bounds.py, the same arithmetic), the separating-axis bound along the
// capsules' closest-point direction u (from b to a) is returned with it,
//   u·c_a − h_a(−R_aᵀu) − u·c_b − h_b(R_bᵀu)  (> 0: the links' geometry is apart),
// NaN elsewhere.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "kinematics.hpp"

namespace py = pybind11;

namespace {

using DArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using IArray = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>;

inline double dot3(const double* a, const double* b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

inline double clip1(double x) { return std::min(1.0, std::max(-1.0, x)); }

/// Rounding allowance of the broad phase's skip of far pairs (the path lengths' sums) [m].
constexpr double TRAVEL_MARGIN = 1e-9;

/// Distance between the segments ca ± ha and cb ± hb (the numpy reference's closed form); `w`
/// (optional): the vector between the closest points, from b's to a's.
double axis_distance(const double* ca, const double* ha, const double* cb, const double* hb,
                     double* w = nullptr) {
  const double r[3] = {ca[0] - cb[0], ca[1] - cb[1], ca[2] - cb[2]};
  const double aa = dot3(ha, ha), ee = dot3(hb, hb), bb = dot3(ha, hb);
  const double c = dot3(ha, r), f = dot3(hb, r);
  constexpr double tiny = 1e-18;
  const bool point_a = aa <= tiny, point_b = ee <= tiny;
  const double safe_aa = point_a ? 1.0 : aa, safe_ee = point_b ? 1.0 : ee;
  const double denom = aa * ee - bb * bb;
  const bool parallel = denom <= 1e-12 * aa * ee;
  double s = parallel ? 0.0 : clip1((bb * f - c * ee) / denom);
  double t = (bb * s + f) / safe_ee;
  if (t < -1.0)
    s = clip1((-bb - c) / safe_aa);
  else if (t > 1.0)
    s = clip1((bb - c) / safe_aa);
  t = clip1(t);
  if (point_a) {  // a capsule that is a sphere (its axis a point)
    s = 0.0;
    if (!point_b) t = clip1(f / safe_ee);
  }
  if (point_b) {
    if (!point_a) s = clip1(-c / safe_aa);
    t = 0.0;
  }
  double d2 = 0.0;
  for (int i = 0; i < 3; ++i) {
    const double v = r[i] + s * ha[i] - t * hb[i];
    if (w != nullptr) w[i] = v;
    d2 += v * v;
  }
  return std::sqrt(d2);
}

/// Upper bound on the support function tabulated in `table` ((6, n + 1, n + 1)) along unit `u`
/// (support_bounds.support_bounds).
double support_bound(const double* table, int n, const double* u) {
  int k = 0;
  for (int i = 1; i < 3; ++i)
    if (std::abs(u[i]) > std::abs(u[k])) k = i;
  const double major = u[k];
  const double scale = std::abs(major);
  const int face = 2 * k + (major > 0 ? 1 : 0);
  const double x = (u[(k + 1) % 3] / scale + 1.0) * 0.5 * n;
  const double y = (u[(k + 2) % 3] / scale + 1.0) * 0.5 * n;
  const int ix = std::min(std::max(static_cast<int>(std::floor(x)), 0), n - 1);
  const int iy = std::min(std::max(static_cast<int>(std::floor(y)), 0), n - 1);
  const double fx = x - ix, fy = y - iy;
  const int side = n + 1;
  const double* f = table + static_cast<size_t>(face) * side * side;
  const double h00 = f[ix * side + iy], h10 = f[(ix + 1) * side + iy];
  const double h01 = f[ix * side + iy + 1], h11 = f[(ix + 1) * side + iy + 1];
  if (fx + fy <= 1.0) return scale * ((1.0 - fx - fy) * h00 + fx * h10 + fy * h01);
  return scale * ((fx + fy - 1.0) * h11 + (1.0 - fx) * h01 + (1.0 - fy) * h10);
}

void check_count(const py::array& a, py::ssize_t expected, const char* what) {
  if (a.size() != expected)
    throw py::value_error(std::string(what) + ": expected " + std::to_string(expected) +
                          " values, got " + std::to_string(a.size()));
}

/// The clearances below `within` of the capsule pairs over the rows of `q` (file comment).
py::tuple capsule_clearances(rt::Kinematics& kin, const DArray& q, const IArray& frames,
                             const DArray& ends, const DArray& radii, const IArray& pairs,
                             double within, const DArray& below, const DArray& supports,
                             const IArray& has_support) {
  if (q.ndim() != 2 || q.shape(1) != kin.nq())
    throw py::value_error("q: expected (K, " + std::to_string(kin.nq()) + ") configurations");
  const py::ssize_t n_rows = q.shape(0);
  const py::ssize_t n_links = frames.size();
  check_count(ends, 6 * n_links, "ends (L, 2, 3)");
  check_count(radii, n_links, "radii (L,)");
  if (pairs.size() % 2 != 0) throw py::value_error("pairs: expected (P, 2) capsule indices");
  const py::ssize_t n_pairs = pairs.size() / 2;
  const std::int64_t* frame = frames.data();
  const std::int64_t* pair = pairs.data();
  for (py::ssize_t l = 0; l < n_links; ++l)
    if (frame[l] < 0 || frame[l] >= kin.nframes())
      throw py::index_error("frames: frame index " + std::to_string(frame[l]) + " out of range");
  for (py::ssize_t j = 0; j < 2 * n_pairs; ++j)
    if (pair[j] < 0 || pair[j] >= n_links)
      throw py::index_error("pairs: capsule index " + std::to_string(pair[j]) + " out of range");
  if (std::isnan(within)) throw py::value_error("within: not a number");
  // support tables: (L, 6, n + 1, n + 1), used where has_support[l]; none (size 0) for no proof
  const bool proving = supports.size() > 0;
  int grid = 0;
  if (proving) {
    check_count(below, n_pairs, "below (P,)");
    check_count(has_support, n_links, "has_support (L,)");
    const double side = std::sqrt(static_cast<double>(supports.size()) / (6.0 * n_links));
    const int s = static_cast<int>(std::lround(side));
    if (s < 2 || static_cast<py::ssize_t>(6) * s * s * n_links != supports.size())
      throw py::value_error("supports: expected (L, 6, n + 1, n + 1) values");
    grid = s - 1;
  }
  const double* bound = proving ? below.data() : nullptr;
  const double* table = proving ? supports.data() : nullptr;
  const std::int64_t* tabled = proving ? has_support.data() : nullptr;
  const size_t table_size = static_cast<size_t>(6) * (grid + 1) * (grid + 1);

  // each capsule's axis in its link frame: midpoint m, half axis h; bounding sphere |h| + r
  std::vector<double> middle(3 * n_links), half(3 * n_links), sphere(n_links);
  const double* e = ends.data();
  for (py::ssize_t l = 0; l < n_links; ++l) {
    for (int i = 0; i < 3; ++i) {
      middle[3 * l + i] = (e[6 * l + i] + e[6 * l + 3 + i]) / 2.0;
      half[3 * l + i] = (e[6 * l + 3 + i] - e[6 * l + i]) / 2.0;
    }
    sphere[l] = std::sqrt(dot3(&half[3 * l], &half[3 * l])) + radii.data()[l];
  }
  const double* radius = radii.data();
  std::vector<std::vector<std::int64_t>> rows_of(n_pairs);
  std::vector<std::vector<double>> clearance_of(n_pairs), separation_of(n_pairs);
  {
    py::gil_scoped_release release;
    std::vector<double> centre(3 * n_links), axis(3 * n_links);
    // per link: the path length of its centre over the rows so far [m]; per pair: the sum of its
    // two links' path lengths below which their spheres are still apart (the broad phase's gap
    // when last tested, less a rounding margin): a far pair is not tested again until its links
    // could have closed that gap
    std::vector<double> travel(n_links, 0.0);
    std::vector<double> apart_until(n_pairs, -1.0);
    const double* qs = q.data();
    for (py::ssize_t k = 0; k < n_rows; ++k) {
      kin.forward(qs + k * kin.nq(), false);  // placements only: no Jacobian columns
      for (py::ssize_t l = 0; l < n_links; ++l) {
        const double* R = kin.frame_rotation(static_cast<int>(frame[l]));
        const double* p = kin.frame_translation(static_cast<int>(frame[l]));
        const double* m = &middle[3 * l];
        const double* h = &half[3 * l];
        double moved2 = 0.0;
        for (int i = 0; i < 3; ++i) {
          const double* row = R + 3 * i;
          const double c = p[i] + row[0] * m[0] + row[1] * m[1] + row[2] * m[2];
          moved2 += (c - centre[3 * l + i]) * (c - centre[3 * l + i]);
          centre[3 * l + i] = c;
          axis[3 * l + i] = row[0] * h[0] + row[1] * h[1] + row[2] * h[2];
        }
        if (k > 0) travel[l] += std::sqrt(moved2);
      }
      for (py::ssize_t j = 0; j < n_pairs; ++j) {
        const std::int64_t a = pair[2 * j], b = pair[2 * j + 1];
        const double travelled = travel[a] + travel[b];
        if (travelled < apart_until[j]) continue;  // still apart (the bound above)
        const double* ca = &centre[3 * a];
        const double* cb = &centre[3 * b];
        const double g[3] = {ca[0] - cb[0], ca[1] - cb[1], ca[2] - cb[2]};
        const double reach = sphere[a] + sphere[b] + within;
        if (reach <= 0.0) continue;  // never within
        const double gap2 = dot3(g, g);
        if (gap2 >= reach * reach) {
          apart_until[j] = travelled + (std::sqrt(gap2) - reach) - TRAVEL_MARGIN;
          continue;
        }
        double w[3];
        const double d =
            axis_distance(ca, &axis[3 * a], cb, &axis[3 * b], w) - (radius[a] + radius[b]);
        if (d < within) {
          rows_of[j].push_back(k);
          clearance_of[j].push_back(d);
          double separation = std::numeric_limits<double>::quiet_NaN();
          const double norm = std::sqrt(dot3(w, w));
          if (proving && d < bound[j] && tabled[a] && tabled[b] && norm > 1e-12) {
            // u in each link's frame: Rᵀu
            double u[3], ua[3], ub[3];
            for (int i = 0; i < 3; ++i) u[i] = w[i] / norm;
            const double* Ra = kin.frame_rotation(static_cast<int>(frame[a]));  // this row's
            const double* Rb = kin.frame_rotation(static_cast<int>(frame[b]));
            for (int i = 0; i < 3; ++i) {
              ua[i] = -(Ra[i] * u[0] + Ra[3 + i] * u[1] + Ra[6 + i] * u[2]);
              ub[i] = Rb[i] * u[0] + Rb[3 + i] * u[1] + Rb[6 + i] * u[2];
            }
            separation = dot3(u, ca) - support_bound(table + a * table_size, grid, ua) -
                         dot3(u, cb) - support_bound(table + b * table_size, grid, ub);
          }
          separation_of[j].push_back(separation);
        }
      }
    }
  }
  IArray offsets(n_pairs + 1);
  std::int64_t* offset = offsets.mutable_data();
  offset[0] = 0;
  for (py::ssize_t j = 0; j < n_pairs; ++j)
    offset[j + 1] = offset[j] + static_cast<std::int64_t>(rows_of[j].size());
  IArray rows(offset[n_pairs]);
  DArray clearances(offset[n_pairs]), separations(offset[n_pairs]);
  for (py::ssize_t j = 0; j < n_pairs; ++j) {
    std::copy(rows_of[j].begin(), rows_of[j].end(), rows.mutable_data() + offset[j]);
    std::copy(clearance_of[j].begin(), clearance_of[j].end(),
              clearances.mutable_data() + offset[j]);
    std::copy(separation_of[j].begin(), separation_of[j].end(),
              separations.mutable_data() + offset[j]);
  }
  return py::make_tuple(offsets, rows, clearances, separations);
}

}  // namespace

void bind_clearance(py::module_& m) {
  m.def("capsule_clearances", &capsule_clearances, py::arg("kinematics"), py::arg("q"),
        py::arg("frames"), py::arg("ends"), py::arg("radii"), py::arg("pairs"),
        py::arg("within"), py::arg("below") = DArray(0), py::arg("supports") = DArray(0),
        py::arg("has_support") = IArray(0),
        "Clearances [m] below `within` of capsule pairs on every row of q (K, nq).\n\n"
        "Capsule l: segment ends[l] (2, 3) in registered frame frames[l] of the kinematics, radius\n"
        "radii[l] [m]; pairs (P, 2) capsule indices. Returns (offsets (P+1,), rows, clearances,\n"
        "separations): pair j's rows (in time order), clearances and separations are\n"
        "[offsets[j], offsets[j+1]). separations: where the clearance is below below[j] and both\n"
        "links have a support table (supports (L, 6, n+1, n+1) about each capsule's axis\n"
        "midpoint, used where has_support[l]), the separating-axis bound along the closest-point\n"
        "direction [m] (> 0: apart); NaN elsewhere (and everywhere without supports).");
}
