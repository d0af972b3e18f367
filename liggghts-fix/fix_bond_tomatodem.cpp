// Bonded-particle model, incremental form (Potyondy & Cundall 2004; EDEM "Hertz-Mindlin
// with bonding"). Conventions, in the words the project's documentation uses:
//
// * Bond between particles a = tag[0] and b = tag[1]; n is the unit vector a -> b.
// * Contact point c on the centre line, split by radius: c = x_a + d r_a/(r_a+r_b) n; with
//   `point middle`, in the middle of the overlap or gap: c = x_a + (d + r_a - r_b)/2 n
//   (Potyondy & Cundall's contact point, and YADE's ScGeom). The two coincide for touching
//   particles and differ by (d - r_a - r_b)(1/2 - r_a/(r_a+r_b)) across a gap or overlap.
//   Both particles receive the bond force at c (equal and opposite), so the force pair
//   carries no net torque about any point and angular momentum is conserved.
// * Stored elastic state is what b feels: F_n (scalar along n, negative in tension),
//   F_t (perpendicular to n), M_n (twist, along n), M_t (bending, perpendicular to n).
//   Per step, with v, w the velocity and spin of b relative to a at c:
//     dF_n = -v_n k_n A dt, dF_t = -v_t k_s A dt, dM_n = -w_n k_s J dt,
//     dM_t = -w_t k_n (J/2) dt,   A = pi R_b^2, J = pi R_b^4 / 2.
//   F_t and M_t are first turned with the bond: the rotation that carries last step's n
//   onto this step's n, then a turn about n by the pair's mean spin about n times dt.
// * Breakage, tension positive (sigma = -F_n/A + ...):
//     stress: sigma = -F_n/A + 2|M_t| R_b/J > sigma_max  or  tau = |F_t|/A + |M_n| R_b/J > tau_max
//     force:  sigma = -F_n/A > sigma_max                  or  tau = |F_t|/A > tau_max
//   (force matches YADE's CohFrict law, which never breaks a bond on moments).
//   With `separation F` (F > 0) a bond also breaks when the centre distance exceeds
//   F (r_a + r_b): EDEM keeps a bond only while the two contact spheres (radius F r)
//   overlap, and its contact - with the bond on it - ends when they part.
//   `separation/type T F` (repeatable) gives bond type T its own factor: a larger break
//   stretch for one layer pair (EDEM's contact radius per particle type), the others keep F.
// * `contact off`: an intact bonded pair feels its bond only. The granular pair style has no
//   per-pair switch, so after every neighbour-list build the fix deletes intact bonded pairs
//   from the pair style's list (pre_force: after the build, before the pair forces), and
//   with them their entries of the contact-history list that runs parallel to it. A break
//   asks for a rebuild at the next step, which puts the pair back with a fresh contact
//   history, as a new contact. Off by default, and then the fix neither hooks pre_force nor
//   forces a rebuild, so runs without it are unchanged.
// * Optional damping with ratio beta of the critical value for each bond mode, not
//   stored and not part of the breakage test:
//     F_n,d = -2 beta sqrt(m* k_n A) v_n,    F_t,d = -2 beta sqrt(m* k_s A) v_t,
//     M_n,d = -2 beta sqrt(I* k_s J) w_n,    M_t,d = -2 beta sqrt(I* k_n J/2) w_t,
//   m* = m_a m_b/(m_a+m_b), I* = I_a I_b/(I_a+I_b), I = 2/5 m r^2 (solid sphere).
//
// Errors use error->all even where LAMMPS code would use error->one: the fix is serial
// (refused otherwise), and only error->all reaches the log file when -screen is none.
//
// Time levels: post_force runs after the drift, so x is x(t+dt) and v, omega are the
// half-step values of velocity Verlet; v dt is then exactly the drift of this step.

#include "fix_bond_tomatodem.h"

#include <cerrno>
#include <cmath>
#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <emmintrin.h>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <utility>

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair_gran.h"
#include "update.h"

using namespace LAMMPS_NS;
using namespace FixConst;

#ifdef TOMATODEM_PASS_TIMING
// `make timing` only (build/liggghts-tomatodem-timing; benchmarks/README.md): the wall time
// of each advancing bond pass and of each whole step (one pass start to the next). At exit,
// the minimum, 10th percentile and median of both are appended to the file named by
// $TOMATODEM_TIMING_FILE. On a shared machine load can only lengthen a pass, so the minimum
// over many steps is the steadiest figure there is.
#include <time.h>
namespace {
struct PassTiming {
  std::vector<double> pass_ns_per_bond, step_us;
  double last_start_ns = 0.0;
  static double now_ns() {
    timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return 1e9 * t.tv_sec + t.tv_nsec;
  }
  static double quantile(std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[static_cast<size_t>(q * (v.size() - 1))];
  }
  ~PassTiming() {
    const char *path = std::getenv("TOMATODEM_TIMING_FILE");
    if (!path || pass_ns_per_bond.empty() || step_us.empty()) return;
    FILE *out = std::fopen(path, "a");
    if (!out) return;
    std::fprintf(out, "passes %zu pass_ns_per_bond_step min %.2f p10 %.2f median %.2f step_us min %.1f p10 %.1f median %.1f\n",
                 pass_ns_per_bond.size(), quantile(pass_ns_per_bond, 0.0), quantile(pass_ns_per_bond, 0.1),
                 quantile(pass_ns_per_bond, 0.5), quantile(step_us, 0.0), quantile(step_us, 0.1), quantile(step_us, 0.5));
    std::fclose(out);
  }
} pass_timing;
}  // namespace
#endif

namespace {

const char *const BOND_FILE_MAGIC = "# tomatodem bonds v1";

template <class T>
using V3 = FixBondTomatodem::V3<T>;
typedef FixBondTomatodem::Vec3 Vec3;

// Bonds are worked on four at a time, one per lane of a GCC vector of doubles: the law is
// a long chain of dependent operations per bond (two square roots, three divisions), and
// lanes give the processor independent chains to overlap (measured: 4 lanes beat 2 and 8,
// and one bond at a time by 1.5x). SSE2 is part of x86-64 itself, so this needs no ISA flag
// and runs on every x86-64 machine; each lane rounds exactly as the scalar operation does
// (no FMA, no reassociation), so a bond's result does not depend on its lane.
//
// The pass over the bonds (step_bonds) is built twice, for SSE2 and for AVX, and the loader
// picks one per machine (GCC's target_clones: an ifunc resolved once at start-up). AVX does
// the same four-lane operations in one 256-bit register instead of two and with three-operand
// instructions, which saves the register copies SSE2's two-operand forms need: a third fewer
// instructions per bond. Both give the same bits: every lane operation is the same IEEE
// double operation in the same order (AVX brings no FMA, and -ffp-contract=off in the Makefile
// forbids contraction anyway), so the binary stays portable and its results machine-independent.
// The helpers below are always_inline so that each clone gets its own copy compiled for its
// instruction set. -DTOMATODEM_SSE2_ONLY builds the SSE2 pass alone (make sse2), which the
// tests use to check that both give byte-identical output.
#define KERNEL inline __attribute__((always_inline))
#ifdef TOMATODEM_SSE2_ONLY
#define BOND_PASS_CLONES
#else
#define BOND_PASS_CLONES __attribute__((target_clones("avx", "default")))
#endif
typedef FixBondTomatodem::Wide Wide;
typedef double Half __attribute__((vector_size(16)));  // __m128d
typedef long long WideMask __attribute__((vector_size(32)));  // lane compare results, and shuffle indices
const int LANES = FixBondTomatodem::LANES;

KERNEL Wide root(const Wide &v) {
  const Half lo = _mm_sqrt_pd(Half{v[0], v[1]}), hi = _mm_sqrt_pd(Half{v[2], v[3]});
  return Wide{lo[0], lo[1], hi[0], hi[1]};
}
// Bit l set where lane l of the compare result m is true.
KERNEL int mask_bits(const WideMask &m) {
  const Wide d = (Wide)m;
  return _mm_movemask_pd(Half{d[0], d[1]}) | _mm_movemask_pd(Half{d[2], d[3]}) << 2;
}
// |v| per lane: the sign bit cleared, exactly what fabs does.
KERNEL Wide magnitude(const Wide &v) { return (Wide)((WideMask)v & 0x7fffffffffffffffll); }

template <class T>
KERNEL V3<T> operator+(const V3<T> &a, const V3<T> &b) { return V3<T>{a.x + b.x, a.y + b.y, a.z + b.z}; }
template <class T>
KERNEL V3<T> operator-(const V3<T> &a, const V3<T> &b) { return V3<T>{a.x - b.x, a.y - b.y, a.z - b.z}; }
template <class T>
KERNEL V3<T> operator*(const T &s, const V3<T> &a) { return V3<T>{s * a.x, s * a.y, s * a.z}; }
template <class T>
KERNEL T dot(const V3<T> &a, const V3<T> &b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
template <class T>
KERNEL V3<T> cross(const V3<T> &a, const V3<T> &b) {
  return V3<T>{a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
KERNEL Vec3 load(const double *p) { return Vec3{p[0], p[1], p[2]}; }
typedef V3<Wide> WideVec;

KERNEL Vec3 lane(const WideVec &v, int l) { return Vec3{v.x[l], v.y[l], v.z[l]}; }
KERNEL void set_lane(WideVec &v, int l, const Vec3 &s) {
  v.x[l] = s.x;
  v.y[l] = s.y;
  v.z[l] = s.z;
}
KERNEL Half load_pair(const double *p) {
  Half h;
  std::memcpy(&h, p, sizeof h);
  return h;
}
KERNEL void store_pair(double *p, const Half &h) { std::memcpy(p, &h, sizeof h); }

// Lane loops are unrolled by hand (GCC at -O2 keeps short loops over small arrays as loops
// through the stack, which costs more than the arithmetic).
#define EACH_LANE _Pragma("GCC unroll 4") for (int l = 0; l < LANES; l++)

// The 3-vectors at rows[0..3] (atom data: x, y, z in a row) as one WideVec, lane l from
// rows[l]: each lane's component loaded straight into its place.
KERNEL WideVec gather(const double *const rows[LANES]) {
  return WideVec{Wide{rows[0][0], rows[1][0], rows[2][0], rows[3][0]}, Wide{rows[0][1], rows[1][1], rows[2][1], rows[3][1]},
                 Wide{rows[0][2], rows[1][2], rows[2][2], rows[3][2]}};
}
// to[l] - from[l] for the rows of two atoms per lane: the (x, y) pairs subtracted in 128-bit
// halves as they are loaded, then moved into lanes, which needs half the loads and lane
// moves of gathering both and subtracting. Same IEEE subtractions, same bits.
KERNEL WideVec difference(const double *const to[LANES], const double *const from[LANES]) {
  Half xy[LANES];
  double z[LANES];
  EACH_LANE {
    xy[l] = load_pair(to[l]) - load_pair(from[l]);
    z[l] = to[l][2] - from[l][2];
  }
  const Wide lo = __builtin_shuffle(Wide{xy[0][0], xy[0][1], 0.0, 0.0}, Wide{xy[2][0], xy[2][1], 0.0, 0.0}, WideMask{0, 1, 4, 5});
  const Wide hi = __builtin_shuffle(Wide{xy[1][0], xy[1][1], 0.0, 0.0}, Wide{xy[3][0], xy[3][1], 0.0, 0.0}, WideMask{0, 1, 4, 5});
  return WideVec{__builtin_shuffle(lo, hi, WideMask{0, 4, 2, 6}), __builtin_shuffle(lo, hi, WideMask{1, 5, 3, 7}),
                 Wide{z[0], z[1], z[2], z[3]}};
}

// The inverse for adding forces: lane l of v as its (x, y) pair and its z.
struct Rows {
  Half xy[LANES];
  double z[LANES];
};
KERNEL Rows rows_of(const WideVec &v) {
  const Wide lo = __builtin_shuffle(v.x, v.y, WideMask{0, 4, 2, 6}), hi = __builtin_shuffle(v.x, v.y, WideMask{1, 5, 3, 7});
  return Rows{{Half{lo[0], lo[1]}, Half{hi[0], hi[1]}, Half{lo[2], lo[3]}, Half{hi[2], hi[3]}}, {v.z[0], v.z[1], v.z[2], v.z[3]}};
}
// p[0..2] += (xy, z), the same three IEEE additions as one at a time.
KERNEL void add_to(double *p, const Half &xy, double z) {
  store_pair(p, load_pair(p) + xy);
  p[2] += z;
}
KERNEL void subtract_from(double *p, const Half &xy, double z) {
  store_pair(p, load_pair(p) - xy);
  p[2] -= z;
}

// Four aligned rows of four doubles transposed: lane l of result k is rows[l][k].
KERNEL void transpose(const Wide *const rows[LANES], Wide out[LANES]) {
  const Wide r0 = *rows[0], r1 = *rows[1], r2 = *rows[2], r3 = *rows[3];
  const Wide a = __builtin_shuffle(r0, r1, WideMask{0, 4, 2, 6}), b = __builtin_shuffle(r0, r1, WideMask{1, 5, 3, 7});
  const Wide c = __builtin_shuffle(r2, r3, WideMask{0, 4, 2, 6}), d = __builtin_shuffle(r2, r3, WideMask{1, 5, 3, 7});
  out[0] = __builtin_shuffle(a, c, WideMask{0, 1, 4, 5});
  out[1] = __builtin_shuffle(b, d, WideMask{0, 1, 4, 5});
  out[2] = __builtin_shuffle(a, c, WideMask{2, 3, 6, 7});
  out[3] = __builtin_shuffle(b, d, WideMask{2, 3, 6, 7});
}

// Turns v (perpendicular to the bond) with the bond over one step. First the rotation
// that carries unit vector n0 onto unit vector n1 about n0 x n1: for v perpendicular to n0
// it is exactly v - (v.n1)/(1 + n0.n1) (n0 + n1) (two reflections, through the plane
// normal to n0 + n1 and then the plane normal to n1), which needs neither the axis nor a
// sine and is a third of the work of Rodrigues' form. For any v its result has no part
// along n1 (r.n1 = v.n1 - v.n1 = 0), so round-off left along the bond by one step is
// removed by the next instead of building up. Then a turn about n1 with the Cayley
// coefficients cay_c, cay_s of the angle phi (see bond_law), which is exactly orthogonal and
// needs no libm: sin/cos differ in the last bit between libm's CPU-dependent variants. Its
// angle 2 atan(phi/2) differs from phi by phi^3/12, 1e-10 relative at phi = 1e-3 rad per step.
KERNEL WideVec turned_with_bond(const WideVec &v, const WideVec &n0_plus_n1, const WideVec &n1,
                                const Wide &inv_1pc, const Wide &cay_c, const Wide &cay_s) {
  const WideVec r = v - (dot(v, n1) * inv_1pc) * n0_plus_n1;
  return cay_c * r + cay_s * cross(n1, r);
}

// What the bond law needs of LANES bonds, one per lane, and what it gives back.
struct BondLanes {
  WideVec d, dv, wa, wb;  // x_b - x_a (nearest image), v_b - v_a; spins of a and b
  Wide point_a, kn_a, ks_j, ks_a_dt, kn_j2_dt;  // point_a: Params::point_a; ks_a_dt, kn_j2_dt: k_s A dt, k_n J/2 dt
  Wide c_normal, c_shear, c_twist, c_bend;  // damping coefficients, damped runs only
  Wide fn, mn;  // stored state: read, and written back when advancing
  WideVec ft, mt, n;
  Wide len, la, ft_len, mt_len;      // distance, |c - x_a|, |F_t|, |M_t|
  WideVec force, torque_a, torque_b;  // force on b (a gets -force); torques: b gets +torque_b, a -torque_a
};

// The bond law of docs/bond-model.md on every lane (conventions: top of this file).
KERNEL void bond_law(BondLanes &s, double dt, bool advance, bool damped, bool middle) {
  const Wide len = root(dot(s.d, s.d));
  const WideVec n = (1.0 / len) * s.d;
  const Wide la = middle ? 0.5 * len + s.point_a : len * s.point_a, lb = len - la;  // |c - x_a|, |c - x_b|

  // Velocity of b relative to a at c: v_b + w_b x (c - x_b) - v_a - w_a x (c - x_a),
  // with c - x_a = la n and c - x_b = -lb n, i.e. v_b - v_a - (lb w_b + la w_a) x n.
  const WideVec vrel = s.dv - cross(lb * s.wb + la * s.wa, n);
  const WideVec wrel = s.wb - s.wa;
  const Wide vn = dot(vrel, n), wn = dot(wrel, n);
  const WideVec vt = vrel - vn * n, wt = wrel - wn * n;

  if (advance) {
    // Turn about n by phi = the pair's mean spin about n times dt; t = tan of half the
    // Cayley angle = phi / 2.
    const Wide t = 0.25 * (dot(s.wa, n) + dot(s.wb, n)) * dt;
    const Wide scale = 1.0 / (1.0 + t * t);
    const Wide cay_c = (1.0 - t * t) * scale, cay_s = 2.0 * t * scale;
    const Wide inv_1pc = 1.0 / (1.0 + dot(s.n, n));
    const WideVec n0_plus_n1 = s.n + n;
    s.ft = turned_with_bond(s.ft, n0_plus_n1, n, inv_1pc, cay_c, cay_s) - s.ks_a_dt * vt;
    s.mt = turned_with_bond(s.mt, n0_plus_n1, n, inv_1pc, cay_c, cay_s) - s.kn_j2_dt * wt;
    s.fn = s.fn - vn * s.kn_a * dt;
    s.mn = s.mn - wn * s.ks_j * dt;
    s.n = n;
    s.ft_len = root(dot(s.ft, s.ft));
    s.mt_len = root(dot(s.mt, s.mt));
  }

  WideVec force = s.fn * n + s.ft, moment = s.mn * n + s.mt;
  if (damped) {
    force = force - (s.c_normal * vn * n + s.c_shear * vt);
    moment = moment - (s.c_twist * wn * n + s.c_bend * wt);
  }
  // The force acts at c on both: torque on b is (c - x_b) x force = -lb n x force, on a
  // it is (c - x_a) x (-force) = -la n x force.
  const WideVec n_x_force = cross(n, force);
  s.force = force;
  s.torque_b = moment - lb * n_x_force;
  s.torque_a = la * n_x_force + moment;
  s.len = len;
  s.la = la;
}

bool parse_double(const std::string &s, double &out) {
  const char *p = s.c_str();
  char *end = NULL;
  errno = 0;
  out = std::strtod(p, &end);
  return end != p && *end == '\0' && errno == 0 && std::isfinite(out);
}

bool parse_positive_int(const std::string &s, long &out) {
  const char *p = s.c_str();
  char *end = NULL;
  errno = 0;
  out = std::strtol(p, &end, 10);
  return end != p && *end == '\0' && errno == 0 && out > 0 && out <= 2147483647L;
}

}  // namespace

FixBondTomatodem::FixBondTomatodem(LAMMPS *lmp, int narg, char **arg)
    : Fix(lmp, narg, arg), slots_(0), intact_(0), placed_(false), criterion_(STRESS), damping_(0.0),
      separation_(0.0), contact_(true), middle_(false), breaklog_(NULL), frame_every_(0), nbonds_(0), periodic_(false), verified_at_build_(-1),
      excluded_at_build_(-1) {
  for (int t = 0; t < MAX_TYPES; t++) nbroken_type_[t] = 0;
  for (int t = 0; t < MAX_TYPES; t++) separation_type_[t] = -1.0;

  if (comm->nprocs > 1)
    error->all(FLERR, "fix tomatodem/bond runs on one MPI process only (bond state is a "
                      "serial global list)");
  if (igroup != 0) error->all(FLERR, "fix tomatodem/bond acts on the bonds in its file: use group all");

  const char *bondfile = NULL;
  const char *logfile = NULL;
  for (int iarg = 3; iarg < narg; iarg += 2) {
    if (iarg + 1 >= narg) error->all(FLERR, "Illegal fix tomatodem/bond command: keyword without value");
    const char *key = arg[iarg];
    const std::string val(arg[iarg + 1]);
    if (std::strcmp(key, "file") == 0) {
      bondfile = arg[iarg + 1];
    } else if (std::strcmp(key, "criterion") == 0) {
      if (val == "stress") criterion_ = STRESS;
      else if (val == "force") criterion_ = FORCE;
      else error->all(FLERR, "fix tomatodem/bond: criterion must be stress or force");
    } else if (std::strcmp(key, "damping") == 0) {
      if (!parse_double(val, damping_) || damping_ < 0.0)
        error->all(FLERR, "fix tomatodem/bond: damping must be a finite ratio >= 0");
    } else if (std::strcmp(key, "separation") == 0) {
      if (!parse_double(val, separation_) || separation_ < 0.0)
        error->all(FLERR, "fix tomatodem/bond: separation must be a finite factor >= 0 (0: off)");
    } else if (std::strcmp(key, "separation/type") == 0) {
      // Two values: the type, then its factor.
      long type;
      double factor;
      if (iarg + 2 >= narg || !parse_positive_int(val, type) || type > MAX_TYPES ||
          !parse_double(std::string(arg[iarg + 2]), factor) || factor < 0.0)
        error->all(FLERR, "fix tomatodem/bond: separation/type needs a bond type (1..8) and a finite factor >= 0 (0: off)");
      separation_type_[type - 1] = factor;
      iarg++;
    } else if (std::strcmp(key, "contact") == 0) {
      if (val == "on") contact_ = true;
      else if (val == "off") contact_ = false;
      else error->all(FLERR, "fix tomatodem/bond: contact must be on or off");
    } else if (std::strcmp(key, "point") == 0) {
      if (val == "split") middle_ = false;
      else if (val == "middle") middle_ = true;
      else error->all(FLERR, "fix tomatodem/bond: point must be split or middle");
    } else if (std::strcmp(key, "breaklog") == 0) {
      logfile = arg[iarg + 1];
    } else if (std::strcmp(key, "frames") == 0) {
      long every;
      if (iarg + 2 >= narg || !parse_positive_int(val, every))
        error->all(FLERR, "fix tomatodem/bond: frames needs EVERY (steps, > 0) and a file name with one '*'");
      frame_every_ = every;
      frame_pattern_ = arg[iarg + 2];
      const size_t star = frame_pattern_.find('*');
      if (star == std::string::npos || frame_pattern_.find('*', star + 1) != std::string::npos)
        error->all(FLERR, "fix tomatodem/bond: the frames file name needs exactly one '*' (the step)");
      iarg++;  // the keyword took two values
    } else {
      error->all(FLERR, "Illegal fix tomatodem/bond command: unknown keyword");
    }
  }
  if (!bondfile) error->all(FLERR, "fix tomatodem/bond needs: file BONDFILE");
  read_bond_file(bondfile);

  if (logfile) {
    breaklog_ = std::fopen(logfile, "w");
    if (!breaklog_) error->all(FLERR, "fix tomatodem/bond: cannot open breaklog file");
    std::fprintf(breaklog_, "step,time_s,type,id1,id2,x_m,y_m,z_m,criterion,sigma_Pa,tau_Pa\n");
    std::fflush(breaklog_);
  }

  if (!contact_) {
    // Neighbor::decide rebuilds on a step equal to next_reneighbor (set when a bond breaks).
    force_reneighbor = 1;
    next_reneighbor = -1;
  }

  vector_flag = 1;
  size_vector = 3 + MAX_TYPES;
  global_freq = 1;
  extvector = 0;
}

FixBondTomatodem::~FixBondTomatodem() {
  if (breaklog_) std::fclose(breaklog_);
}

int FixBondTomatodem::setmask() { return contact_ ? POST_FORCE : POST_FORCE | PRE_FORCE; }

void FixBondTomatodem::read_bond_file(const char *path) {
  std::ifstream in(path);
  if (!in) error->all(FLERR, "fix tomatodem/bond: cannot open bond file");
  std::string line;
  if (!std::getline(in, line) || line != BOND_FILE_MAGIC)
    error->all(FLERR, "fix tomatodem/bond: bond file must start with '# tomatodem bonds v1'");

  char msg[256];
  long declared = -1;
  long lineno = 1;
  std::set<std::pair<int, int> > seen;
  // (type, k_n, k_s, sigma_max, tau_max, R_b) -> index into params_
  std::map<std::vector<double>, int> param_index;
  while (std::getline(in, line)) {
    lineno++;
    std::istringstream ss(line);
    std::vector<std::string> fields;
    std::string tok;
    while (ss >> tok) fields.push_back(tok);
    if (fields.empty() || fields[0][0] == '#') continue;

    if (declared < 0) {
      long m;
      if (fields.size() != 1 || !parse_positive_int(fields[0], m)) {
        std::snprintf(msg, sizeof msg, "fix tomatodem/bond: line %ld: expected the bond count", lineno);
        error->all(FLERR, msg);
      }
      declared = m;
      groups_.reserve((m + LANES - 1) / LANES);
      continue;
    }

    long id1, id2, type;
    double val[5];
    bool ok = fields.size() == 8 && parse_positive_int(fields[0], id1) &&
              parse_positive_int(fields[1], id2) && parse_positive_int(fields[2], type) &&
              id1 != id2 && type <= MAX_TYPES;
    for (int k = 0; ok && k < 5; k++) ok = parse_double(fields[3 + k], val[k]) && val[k] > 0.0;
    if (!ok) {
      std::snprintf(msg, sizeof msg,
                    "fix tomatodem/bond: line %ld: expected 'id1 id2 type(1..%d) kn ks "
                    "sigma_max tau_max rb' with distinct ids and finite positive values",
                    lineno, MAX_TYPES);
      error->all(FLERR, msg);
    }
    if (!seen.insert(std::make_pair(std::min(id1, id2), std::max(id1, id2))).second) {
      std::snprintf(msg, sizeof msg, "fix tomatodem/bond: line %ld: pair %ld %ld bonded twice", lineno, id1, id2);
      error->all(FLERR, msg);
    }
    const double key[] = {static_cast<double>(type), val[0], val[1], val[2], val[3], val[4]};
    const std::pair<std::map<std::vector<double>, int>::iterator, bool> slot =
        param_index.insert(std::make_pair(std::vector<double>(key, key + 6), static_cast<int>(params_.size())));
    if (slot.second) {
      const double kn = val[0], ks = val[1], rb = val[4];
      const double area = M_PI * rb * rb, polar = 0.5 * M_PI * rb * rb * rb * rb;
      Params p;
      p.type = type;
      p.kn_a = kn * area;
      p.ks_a = ks * area;
      p.ks_j = ks * polar;
      p.kn_j2 = 0.5 * kn * polar;
      p.sigma_max = val[2];
      p.tau_max = val[3];
      p.inv_area = 1.0 / area;
      p.twist_stress = rb / polar;
      p.bend_stress = 2.0 * rb / polar;
      p.point_a = p.gap_max = 0.0;  // set with the radii
      params_.push_back(p);
    }
    const size_t k = slots_++;
    const int l = k % LANES;
    if (l == 0) {
      // All state zero until place_bonds; lanes not filled stay dead padding.
      BondGroup g;
      std::memset(&g, 0, sizeof g);
      g.dead = (1 << LANES) - 1;
      groups_.push_back(g);
      BondTags t;
      std::memset(&t, 0, sizeof t);
      tags_.push_back(t);
    }
    BondGroup &g = groups_.back();
    tags_.back().tag[0][l] = id1;
    tags_.back().tag[1][l] = id2;
    g.param[l] = slot.first->second;
    g.dead &= ~(1 << l);
  }
  if (declared < 0 || static_cast<long>(slots_) != declared) {
    std::snprintf(msg, sizeof msg, "fix tomatodem/bond: bond file declares %ld bonds but lists %ld",
                  declared, static_cast<long>(slots_));
    error->all(FLERR, msg);
  }
  intact_ = slots_;
  nbonds_ = static_cast<int>(slots_);
}

template <class T>
T *FixBondTomatodem::Aligned<T>::allocate(size_t n) {
  void *p = NULL;
  if (posix_memalign(&p, 64, n * sizeof(T)) != 0) throw std::bad_alloc();
  return static_cast<T *>(p);
}

void FixBondTomatodem::init() {
  if (!atom->sphere_flag || !atom->omega_flag || !atom->torque_flag || !atom->rmass_flag)
    error->all(FLERR, "fix tomatodem/bond requires atom_style sphere");
  if (atom->map_style == 0) error->all(FLERR, "fix tomatodem/bond requires atom_modify map array");
  if (!contact_ && !force->pair_match("gran", 0))
    error->all(FLERR, "fix tomatodem/bond: contact off needs a granular pair style (pair_style gran)");
}

int FixBondTomatodem::local_index(int tag) {
  // map() indexes an array of map_tag_max + 1 entries: larger tags must not reach it.
  const int m = tag <= atom->map_tag_max ? atom->map(tag) : -1;
  if (m < 0 || m >= atom->nlocal) {
    char msg[128];
    std::snprintf(msg, sizeof msg, "fix tomatodem/bond: bonded atom %d does not exist (lost?)", tag);
    error->all(FLERR, msg);
  }
  return m;
}

// x_j - x_i, nearest image.
KERNEL Vec3 FixBondTomatodem::separation(int i, int j) {
  double **x = atom->x;
  double d[3] = {x[j][0] - x[i][0], x[j][1] - x[i][1], x[j][2] - x[i][2]};
  if (periodic_) domain->minimum_image(d);
  return load(d);
}

// Unit vector from atom i to atom j (nearest image) into n; returns their distance.
double FixBondTomatodem::bond_axis(int i, int j, Vec3 &n) {
  const Vec3 d = separation(i, j);
  const double len = std::sqrt(dot(d, d));
  if (!(len > 0.0)) error->all(FLERR, "fix tomatodem/bond: bonded atoms at the same position");
  n = (1.0 / len) * d;
  return len;
}

// Bonds start unstressed in the geometry of the first run, whatever their gap. Radii and
// masses do not change during a run, so what depends on them alone is worked out here once:
// the contact point and separation limit go into the bond's Params record, one record per
// distinct (bond-file values, r_a, r_b).
void FixBondTomatodem::place_bonds() {
  if (placed_) return;
  periodic_ = domain->xperiodic || domain->yperiodic || domain->zperiodic;
  double *radius = atom->radius, *rmass = atom->rmass;
  if (damping_ > 0.0) damping_groups_.resize(groups_.size());
  if (frame_every_ > 0) rest_length_.resize(slots_);
  const std::vector<Params> from_file(params_);
  params_.clear();
  std::map<std::pair<int, std::pair<double, double> >, int> record;
  for (size_t k = 0; k < slots_; k++) {
    BondGroup &g = groups_[k / LANES];
    const BondTags &t = tags_[k / LANES];
    const int l = k % LANES;
    const int i = g.local[0][l] = local_index(t.tag[0][l]), j = g.local[1][l] = local_index(t.tag[1][l]);
    Vec3 n;
    const double len = bond_axis(i, j, n);
    if (frame_every_ > 0) rest_length_[k] = len;
    set_lane(g.n, l, n);
    const std::pair<std::map<std::pair<int, std::pair<double, double> >, int>::iterator, bool> slot = record.insert(
        std::make_pair(std::make_pair(g.param[l], std::make_pair(radius[i], radius[j])), static_cast<int>(params_.size())));
    if (slot.second) {
      Params p = from_file[g.param[l]];
      const double rsum = radius[i] + radius[j];
      p.point_a = middle_ ? 0.5 * (radius[i] - radius[j]) : radius[i] / rsum;
      const double factor = separation_type_[p.type - 1] >= 0.0 ? separation_type_[p.type - 1] : separation_;
      p.gap_max = factor > 0.0 ? factor * rsum : HUGE_VAL;
      params_.push_back(p);
    }
    g.param[l] = slot.first->second;
    if (damping_ > 0.0) {
      const Params &p = params_[g.param[l]];
      const double meff = rmass[i] * rmass[j] / (rmass[i] + rmass[j]);
      const double ia = 0.4 * rmass[i] * radius[i] * radius[i];
      const double ib = 0.4 * rmass[j] * radius[j] * radius[j];
      const double ieff = ia * ib / (ia + ib);
      DampingGroup &c = damping_groups_[k / LANES];
      c.normal[l] = 2.0 * damping_ * std::sqrt(meff * p.kn_a);
      c.shear[l] = 2.0 * damping_ * std::sqrt(meff * p.ks_a);
      c.twist[l] = 2.0 * damping_ * std::sqrt(ieff * p.ks_j);
      c.bend[l] = 2.0 * damping_ * std::sqrt(ieff * p.kn_j2);
    }
  }
  // Padding lanes keep record 0, which exists whenever a group does.
  set_lane_params();
  placed_ = true;
}

// What the pass reads of params_, as rows to transpose into lanes. k_s A dt and k_n J/2 dt
// are set at each pass, from the run's time step.
void FixBondTomatodem::set_lane_params() {
  lane_params_.clear();
  for (size_t r = 0; r < params_.size(); r++) {
    const Params &p = params_[r];
    LaneParams q;
    q.law = Wide{p.kn_a, p.ks_j, 0.0, 0.0};
    q.strength = Wide{p.inv_area, p.bend_stress, p.twist_stress, p.sigma_max};
    q.limits = Wide{p.tau_max, p.point_a, p.gap_max, 0.0};
    lane_params_.push_back(q);
  }
}

void FixBondTomatodem::setup(int) {
  place_bonds();
  verified_at_build_ = -1;  // atoms may have been sorted, exchanged or deleted between runs
  apply(false);
  if (frame_every_ > 0 && update->ntimestep % frame_every_ == 0) write_frame();
}

// A frame is written after the step's pass, so it lists the bonds intact after the step's
// breaks, in the state the dump of the same step sees (x does not change after post_force).
void FixBondTomatodem::post_force(int) {
  apply(true);
  if (frame_every_ > 0 && update->ntimestep % frame_every_ == 0) write_frame();
}

// Setup builds the lists and then sets neighbor->ncalls to 0, so setup always excludes and
// the run's first rebuild (ncalls 1) is told apart from it.
void FixBondTomatodem::setup_pre_force(int) {
  exclude_bonded_pairs();
  excluded_at_build_ = neighbor->ncalls;
}

void FixBondTomatodem::pre_force(int) {
  if (neighbor->ncalls == excluded_at_build_) return;
  exclude_bonded_pairs();
  excluded_at_build_ = neighbor->ncalls;
}

// Deletes every intact bonded pair from the granular pair style's neighbour list, keeping
// the contact-history list (a touch flag and dnum doubles per neighbour, indexed like the
// neighbour list and read back by fix contacthistory through the same numneigh) aligned.
void FixBondTomatodem::exclude_bonded_pairs() {
  PairGran *pair = static_cast<PairGran *>(force->pair_match("gran", 0));
  NeighList *list = pair->list;
  NeighList *history = pair->listgranhistory;
  const int dnum = pair->dnum();
  const int nall = atom->nlocal + atom->nghost;
  const int *tag = atom->tag;

  partner_start_.assign(nall + 1, 0);
  std::vector<std::pair<int, int> > ends;
  ends.reserve(2 * intact_);
  for (size_t k = 0; k < slots_; k++) {
    const BondGroup &g = groups_[k / LANES];
    const BondTags &t = tags_[k / LANES];
    const int l = k % LANES;
    if (g.dead >> l & 1) continue;  // broke since the last compaction: its pair is a contact again
    const int i = local_index(t.tag[0][l]), j = local_index(t.tag[1][l]);
    ends.push_back(std::make_pair(i, t.tag[1][l]));
    ends.push_back(std::make_pair(j, t.tag[0][l]));
    partner_start_[i + 1]++;
    partner_start_[j + 1]++;
  }
  for (int i = 0; i < nall; i++) partner_start_[i + 1] += partner_start_[i];
  partner_tag_.resize(ends.size());
  std::vector<int> fill(partner_start_.begin(), partner_start_.end() - 1);
  for (size_t e = 0; e < ends.size(); e++) partner_tag_[fill[ends[e].first]++] = ends[e].second;

  for (int ii = 0; ii < list->inum; ii++) {
    const int i = list->ilist[ii];
    const int *first = &partner_tag_[0] + partner_start_[i], *last = &partner_tag_[0] + partner_start_[i + 1];
    if (first == last) continue;
    int *jlist = list->firstneigh[i];
    int *touch = history ? history->firstneigh[i] : NULL;
    double *shear = history ? history->firstdouble[i] : NULL;
    const int jnum = list->numneigh[i];
    int kept = 0;
    for (int jj = 0; jj < jnum; jj++) {
      if (std::find(first, last, tag[jlist[jj] & NEIGHMASK]) != last) continue;
      if (kept != jj) {
        jlist[kept] = jlist[jj];
        if (history) {
          touch[kept] = touch[jj];
          std::copy(shear + dnum * jj, shear + dnum * (jj + 1), shear + dnum * kept);
        }
      }
      kept++;
    }
    list->numneigh[i] = kept;
  }
}

// Atoms change places (sort, exchange, deletion) only on steps that rebuild the neighbour
// lists, and always before the rebuild; so the cached local indices need checking only once
// after each rebuild. Bonds broken since the last check are dropped here, the others moved
// down in order: one pass of copies per rebuild, where dropping each at once would move
// every later bond on each step with a break.
void FixBondTomatodem::check_local_indices() {
  const int *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const bool damped = !damping_groups_.empty();
  size_t out = 0;
  for (size_t k = 0; k < slots_; k++) {
    BondGroup &g = groups_[k / LANES];
    const BondTags &t = tags_[k / LANES];
    const int l = k % LANES;
    if (g.dead >> l & 1) continue;
    // The tag check catches sorting and exchange alike (tags are unique among the nlocal atoms).
    for (int e = 0; e < 2; e++)
      if (g.local[e][l] >= nlocal || tag[g.local[e][l]] != t.tag[e][l]) g.local[e][l] = local_index(t.tag[e][l]);
    if (out != k) {
      BondGroup &d = groups_[out / LANES];
      BondTags &dt = tags_[out / LANES];
      const int m = out % LANES;
      d.fn[m] = g.fn[l];
      d.mn[m] = g.mn[l];
      set_lane(d.ft, m, lane(g.ft, l));
      set_lane(d.mt, m, lane(g.mt, l));
      set_lane(d.n, m, lane(g.n, l));
      for (int e = 0; e < 2; e++) {
        dt.tag[e][m] = t.tag[e][l];
        d.local[e][m] = g.local[e][l];
      }
      d.param[m] = g.param[l];
      d.dead &= ~(1 << m);
      if (!rest_length_.empty()) rest_length_[out] = rest_length_[k];
      if (damped) {
        const DampingGroup &cg = damping_groups_[k / LANES];
        DampingGroup &cd = damping_groups_[out / LANES];
        cd.normal[m] = cg.normal[l];
        cd.shear[m] = cg.shear[l];
        cd.twist[m] = cg.twist[l];
        cd.bend[m] = cg.bend[l];
      }
    }
    out++;
  }
  slots_ = intact_ = out;
  if (!rest_length_.empty()) rest_length_.resize(out);
  groups_.resize((out + LANES - 1) / LANES);
  tags_.resize(groups_.size());
  if (damped) damping_groups_.resize(groups_.size());
  // Padding lanes point at atom 0 (there is one: a group exists only with intact bonds).
  for (size_t k = out; k < groups_.size() * LANES; k++) {
    BondGroup &g = groups_[k / LANES];
    g.dead |= 1 << (k % LANES);
    g.local[0][k % LANES] = g.local[1][k % LANES] = 0;
  }
}

void FixBondTomatodem::apply(bool advance) {
#ifdef TOMATODEM_PASS_TIMING
  const double start_ns = PassTiming::now_ns();
  const size_t timed_bonds = intact_;
#endif
  // Read once a pass rather than once a bond (the box cannot change its periodicity mid-run).
  periodic_ = domain->xperiodic || domain->yperiodic || domain->zperiodic;
  if (neighbor->ncalls != verified_at_build_) {
    check_local_indices();
    verified_at_build_ = neighbor->ncalls;
  }
  for (size_t p = 0; p < params_.size(); p++) {
    lane_params_[p].law[2] = params_[p].ks_a * update->dt;
    lane_params_[p].law[3] = params_[p].kn_j2 * update->dt;
  }
  // The pass takes atom data at base + 3 i, which is where LAMMPS' memory->grow puts row i
  // (one block, row pointers into it); saves a pointer load per atom and array.
  const int last = atom->nlocal - 1;
  if (last >= 0 && (atom->x[last] != atom->x[0] + 3 * last || atom->v[last] != atom->v[0] + 3 * last ||
                    atom->omega[last] != atom->omega[0] + 3 * last || atom->f[last] != atom->f[0] + 3 * last ||
                    atom->torque[last] != atom->torque[0] + 3 * last))
    error->all(FLERR, "fix tomatodem/bond: atom arrays are not one block per array");
  if (!groups_.empty()) step_bonds(advance);
#ifdef TOMATODEM_PASS_TIMING
  if (advance && timed_bonds > 0) {
    pass_timing.pass_ns_per_bond.push_back((PassTiming::now_ns() - start_ns) / timed_bonds);
    if (pass_timing.last_start_ns > 0.0) pass_timing.step_us.push_back(1e-3 * (start_ns - pass_timing.last_start_ns));
    pass_timing.last_start_ns = start_ns;
  }
#endif
}

// One pass over the bond groups in list order. Per group: the atom data, state and
// constants of its four bonds gathered into lanes, the law, the state stored back, the
// breakage test on all lanes at once; then the forces and torques added one bond at a time
// in list order, which keeps every atom's sums in the order of the one-bond-at-a-time code
// (the results are byte-identical to it). A bond that breaks becomes a dead lane.
template <bool ADVANCE, bool DAMPED>
inline __attribute__((always_inline)) void FixBondTomatodem::pass_groups() {
  const double *const x = atom->x[0], *const v = atom->v[0], *const omega = atom->omega[0];
  double *const f = atom->f[0], *const torque = atom->torque[0];
  const double dt = update->dt;
  const LaneParams *const lp = &lane_params_[0];
#ifdef TOMATODEM_CHECK_VERIFY
  const int *tag = atom->tag;
#endif
  for (size_t k = 0; k < groups_.size(); k++) {
    BondGroup &g = groups_[k];
    int a[LANES], b[LANES];  // offsets of the atoms' rows
    EACH_LANE {
      a[l] = 3 * g.local[0][l];
      b[l] = 3 * g.local[1][l];
    }
    BondLanes s;
    {
      const double *const xa[LANES] = {x + a[0], x + a[1], x + a[2], x + a[3]};
      const double *const xb[LANES] = {x + b[0], x + b[1], x + b[2], x + b[3]};
      s.d = difference(xb, xa);
    }
    if (periodic_)
      EACH_LANE {
        double d[3] = {s.d.x[l], s.d.y[l], s.d.z[l]};
        domain->minimum_image(d);
        set_lane(s.d, l, load(d));
      }
    {
      const double *const va[LANES] = {v + a[0], v + a[1], v + a[2], v + a[3]};
      const double *const vb[LANES] = {v + b[0], v + b[1], v + b[2], v + b[3]};
      const double *const wa[LANES] = {omega + a[0], omega + a[1], omega + a[2], omega + a[3]};
      const double *const wb[LANES] = {omega + b[0], omega + b[1], omega + b[2], omega + b[3]};
      s.dv = difference(vb, va);
      s.wa = gather(wa);
      s.wb = gather(wb);
    }
    const LaneParams *const p[LANES] = {lp + g.param[0], lp + g.param[1], lp + g.param[2], lp + g.param[3]};
    {
      const Wide *const rows[LANES] = {&p[0]->law, &p[1]->law, &p[2]->law, &p[3]->law};
      Wide c[LANES];
      transpose(rows, c);
      s.kn_a = c[0];
      s.ks_j = c[1];
      s.ks_a_dt = c[2];
      s.kn_j2_dt = c[3];
    }
    Wide limits[LANES];  // tau_max, point_a, gap_max
    {
      const Wide *const rows[LANES] = {&p[0]->limits, &p[1]->limits, &p[2]->limits, &p[3]->limits};
      transpose(rows, limits);
      s.point_a = limits[1];
    }
    s.fn = g.fn;
    s.mn = g.mn;
    s.ft = g.ft;
    s.mt = g.mt;
    s.n = g.n;
    if (DAMPED) {
      const DampingGroup &c = damping_groups_[k];
      s.c_normal = c.normal;
      s.c_shear = c.shear;
      s.c_twist = c.twist;
      s.c_bend = c.bend;
    }

    bond_law(s, dt, ADVANCE, DAMPED, middle_);

    int live = ~g.dead & ((1 << LANES) - 1);
    if (mask_bits(~(s.len > 0.0)) & live) error->all(FLERR, "fix tomatodem/bond: bonded atoms at the same position");
    if (ADVANCE) {
      g.fn = s.fn;
      g.mn = s.mn;
      g.ft = s.ft;
      g.mt = s.mt;
      g.n = s.n;
      const Wide *const rows[LANES] = {&p[0]->strength, &p[1]->strength, &p[2]->strength, &p[3]->strength};
      Wide c[LANES];
      transpose(rows, c);
      const Wide inv_area = c[0], bend_stress = c[1], twist_stress = c[2], sigma_max = c[3];
      const Wide tau_max = limits[0];
      Wide sigma = -s.fn * inv_area, tau = s.ft_len * inv_area;
      if (criterion_ == STRESS) {
        sigma = sigma + s.mt_len * bend_stress;
        tau = tau + magnitude(s.mn) * twist_stress;
      }
      const int by_sigma = mask_bits(sigma > sigma_max), by_tau = mask_bits(tau > tau_max);
      const int by_gap = mask_bits(s.len > limits[2]);
      const int broken = (by_sigma | by_tau | by_gap) & live;
      if (broken) {
        EACH_LANE {
          if (!(broken >> l & 1)) continue;
          const int m = 1 << l;
          nbroken_type_[params_[g.param[l]].type - 1]++;
          log_break(g.param[l], tags_[k].tag[0][l], tags_[k].tag[1][l], load(x + a[l]) + s.la[l] * lane(s.n, l), sigma[l], tau[l],
                    by_sigma & by_tau & m ? "sigma+tau" : by_sigma & m ? "sigma" : by_tau & m ? "tau" : "separation");
        }
        // Without contact, the pair's Hertz contact comes back at the next neighbour build.
        if (!contact_) next_reneighbor = update->ntimestep + 1;
        g.dead |= broken;
        live &= ~broken;
        intact_ -= __builtin_popcount(broken);
      }
    }
    const Rows force = rows_of(s.force), torque_a = rows_of(s.torque_a), torque_b = rows_of(s.torque_b);
    EACH_LANE {
      if (!(live >> l & 1)) continue;
#ifdef TOMATODEM_CHECK_VERIFY
      if (tag[a[l] / 3] != tags_[k].tag[0][l] || tag[b[l] / 3] != tags_[k].tag[1][l]) error->all(FLERR, "UNVERIFIED STALE INDEX");
#endif
      add_to(f + b[l], force.xy[l], force.z[l]);
      subtract_from(f + a[l], force.xy[l], force.z[l]);
      add_to(torque + b[l], torque_b.xy[l], torque_b.z[l]);
      subtract_from(torque + a[l], torque_a.xy[l], torque_a.z[l]);
    }
  }
}

// The loops differ only in what they do, so each is its own copy: no per-group test of the
// mode, and an undamped run never touches the damping arrays.
BOND_PASS_CLONES
void FixBondTomatodem::step_bonds(bool advance) {
  const bool damped = !damping_groups_.empty();
  if (advance) {
    if (damped) pass_groups<true, true>();
    else pass_groups<true, false>();
  } else {
    if (damped) pass_groups<false, true>();
    else pass_groups<false, false>();
  }
}

void FixBondTomatodem::log_break(int param, int tag_a, int tag_b, const Vec3 &at, double sigma, double tau,
                                 const char *which) {
  if (!breaklog_) return;
  std::fprintf(breaklog_, "%ld,%.17g,%d,%d,%d,%.17g,%.17g,%.17g,%s,%.17g,%.17g\n",
               static_cast<long>(update->ntimestep), update->get_cur_time(), params_[param].type, tag_a, tag_b,
               at.x, at.y, at.z, which, sigma, tau);
  std::fflush(breaklog_);
}

template <class F>
void FixBondTomatodem::each_intact_bond(F f) const {
  for (size_t k = 0; k < slots_; k++) {
    const BondGroup &g = groups_[k / LANES];
    const int l = k % LANES;
    if (g.dead >> l & 1) continue;
    f(k, params_[g.param[l]], g.fn[l], lane(g.ft, l), g.mn[l], lane(g.mt, l));
  }
}

// One row per intact bond (list order): its atoms, the magnitude of its elastic force
// (F_n n + F_t: what the bond carries, damping not included, as in the breakage test) and the
// stress ratio, the largest utilisation of the break rules in force (docs/frames.md):
//   sigma/sigma_max, tau/tau_max with sigma, tau exactly as the pass forms them, and with
//   `separation F` the stretch over the stretch the rule allows, (d - d0)/(F (r_a + r_b) - d0)
//   (0 without it). The pass breaks a bond once one of them exceeds 1, so an intact bond's
//   ratio is at most 1.
void FixBondTomatodem::write_frame() {
  std::string path(frame_pattern_);
  char step[32];
  std::snprintf(step, sizeof step, "%ld", static_cast<long>(update->ntimestep));
  path.replace(path.find('*'), 1, step);
  FILE *out = std::fopen(path.c_str(), "w");
  if (!out) error->all(FLERR, "fix tomatodem/bond: cannot open a frames file");
  std::fprintf(out, "id1,id2,bond_force_N,sigma_ratio,tau_ratio,separation_ratio,stress_ratio\n");
  each_intact_bond([&](size_t k, const Params &p, double fn, const Vec3 &ft, double mn, const Vec3 &mt) {
    const BondGroup &g = groups_[k / LANES];
    const int l = k % LANES;
    const double ft_len = std::sqrt(dot(ft, ft));
    double sigma = -fn * p.inv_area, tau = ft_len * p.inv_area;
    if (criterion_ == STRESS) {
      sigma = sigma + std::sqrt(dot(mt, mt)) * p.bend_stress;
      tau = tau + std::fabs(mn) * p.twist_stress;
    }
    const Vec3 d = separation(g.local[0][l], g.local[1][l]);
    const double len = std::sqrt(dot(d, d));
    const double rest = rest_length_[k];
    const double by_sigma = sigma / p.sigma_max, by_tau = tau / p.tau_max;
    const double by_gap = separation_ > 0.0 ? (len - rest) / (p.gap_max - rest) : 0.0;
    std::fprintf(out, "%d,%d,%.17g,%.17g,%.17g,%.17g,%.17g\n", tags_[k / LANES].tag[0][l], tags_[k / LANES].tag[1][l],
                 std::sqrt(fn * fn + dot(ft, ft)), by_sigma, by_tau, by_gap, std::max(std::max(by_sigma, by_tau), by_gap));
  });
  if (std::fclose(out) != 0) error->all(FLERR, "fix tomatodem/bond: cannot write a frames file");
}

double FixBondTomatodem::compute_vector(int n) {
  if (n == 0) return static_cast<double>(intact_);
  if (n == 1) return static_cast<double>(nbonds_ - static_cast<int>(intact_));
  if (n == 2) {
    double e = 0.0;
    each_intact_bond([&](size_t, const Params &p, double fn, const Vec3 &ft, double mn, const Vec3 &mt) {
      e += 0.5 * (fn * fn / p.kn_a + dot(ft, ft) / p.ks_a + mn * mn / p.ks_j + dot(mt, mt) / p.kn_j2);
    });
    return e;
  }
  return nbroken_type_[n - 3];
}
