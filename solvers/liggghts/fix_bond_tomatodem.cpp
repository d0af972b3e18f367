// Bonded-particle model, incremental form (Potyondy & Cundall 2004; EDEM "Hertz-Mindlin
// with bonding"). Conventions, in the words the project's documentation uses:
//
// * Bond between particles a = tag[0] and b = tag[1]; n is the unit vector a -> b.
// * Contact point c on the centre line, split by radius: c = x_a + d r_a/(r_a+r_b) n.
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
typedef double Wide __attribute__((vector_size(32)));  // four lanes: two SSE2 registers or one AVX
typedef double Half __attribute__((vector_size(16)));  // __m128d
const int LANES = sizeof(Wide) / sizeof(double);

KERNEL double lane(const Wide &v, int l) { return v[l]; }
KERNEL void set_lane(Wide &v, int l, double s) { v[l] = s; }

KERNEL Wide root(const Wide &v) {
  const Half lo = _mm_sqrt_pd(Half{v[0], v[1]}), hi = _mm_sqrt_pd(Half{v[2], v[3]});
  return Wide{lo[0], lo[1], hi[0], hi[1]};
}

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

KERNEL Vec3 lane(const WideVec &v, int l) { return Vec3{lane(v.x, l), lane(v.y, l), lane(v.z, l)}; }
KERNEL void set_lane(WideVec &v, int l, const Vec3 &s) {
  set_lane(v.x, l, s.x);
  set_lane(v.y, l, s.y);
  set_lane(v.z, l, s.z);
}
KERNEL void add_to(double *p, const Vec3 &a) { p[0] += a.x; p[1] += a.y; p[2] += a.z; }
KERNEL void subtract_from(double *p, const Vec3 &a) { p[0] -= a.x; p[1] -= a.y; p[2] -= a.z; }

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
  WideVec d, va, vb, wa, wb;  // x_b - x_a (nearest image); velocities and spins of a and b
  Wide frac_a, kn_a, ks_a, ks_j, kn_j2;
  Wide c_normal, c_shear, c_twist, c_bend;  // damping coefficients, damped runs only
  Wide fn, mn;  // stored state: read, and written back when advancing
  WideVec ft, mt, n;
  Wide len, la, ft_len, mt_len;      // distance, |c - x_a|, |F_t|, |M_t|
  WideVec force, torque_a, torque_b;  // force on b (a gets -force); torques: b gets +torque_b, a -torque_a
};

// The bond law of DESIGN.md section 3 on every lane (conventions: top of this file).
KERNEL void bond_law(BondLanes &s, double dt, bool advance, bool damped) {
  const Wide len = root(dot(s.d, s.d));
  const WideVec n = (1.0 / len) * s.d;
  const Wide la = len * s.frac_a, lb = len - la;  // |c - x_a|, |c - x_b|

  // Velocity of b relative to a at c: v_b + w_b x (c - x_b) - v_a - w_a x (c - x_a),
  // with c - x_a = la n and c - x_b = -lb n, i.e. v_b - v_a - (lb w_b + la w_a) x n.
  const WideVec vrel = (s.vb - s.va) - cross(lb * s.wb + la * s.wa, n);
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
    const Wide ks_a_dt = s.ks_a * dt, kn_j2_dt = s.kn_j2 * dt;
    s.ft = turned_with_bond(s.ft, n0_plus_n1, n, inv_1pc, cay_c, cay_s) - ks_a_dt * vt;
    s.mt = turned_with_bond(s.mt, n0_plus_n1, n, inv_1pc, cay_c, cay_s) - kn_j2_dt * wt;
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
    : Fix(lmp, narg, arg), placed_(false), criterion_(STRESS), damping_(0.0), separation_(0.0),
      contact_(true), breaklog_(NULL), nbonds_(0), periodic_(false), verified_at_build_(-1),
      excluded_at_build_(-1) {
  for (int t = 0; t < MAX_TYPES; t++) nbroken_type_[t] = 0;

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
    } else if (std::strcmp(key, "contact") == 0) {
      if (val == "on") contact_ = true;
      else if (val == "off") contact_ = false;
      else error->all(FLERR, "fix tomatodem/bond: contact must be on or off");
    } else if (std::strcmp(key, "breaklog") == 0) {
      logfile = arg[iarg + 1];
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
      bonds_.reserve(m);
      continue;
    }

    Bond b;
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
    b.tag[0] = id1;
    b.tag[1] = id2;
    b.local[0] = b.local[1] = -1;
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
      params_.push_back(p);
    }
    b.param = slot.first->second;
    // Set from the particles by place_bonds.
    b.frac_a = b.gap_max = 0.0;
    b.fn = b.mn = 0.0;
    b.ft = b.mt = b.n = Vec3();
    bonds_.push_back(b);
  }
  if (declared < 0 || static_cast<long>(bonds_.size()) != declared) {
    std::snprintf(msg, sizeof msg, "fix tomatodem/bond: bond file declares %ld bonds but lists %ld",
                  declared, static_cast<long>(bonds_.size()));
    error->all(FLERR, msg);
  }
  nbonds_ = static_cast<int>(bonds_.size());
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
// masses do not change during a run, so what depends on them alone is worked out here once.
void FixBondTomatodem::place_bonds() {
  if (placed_) return;
  periodic_ = domain->xperiodic || domain->yperiodic || domain->zperiodic;
  double *radius = atom->radius, *rmass = atom->rmass;
  if (damping_ > 0.0) damping_coeffs_.resize(bonds_.size());
  for (size_t k = 0; k < bonds_.size(); k++) {
    Bond &b = bonds_[k];
    const int i = b.local[0] = local_index(b.tag[0]), j = b.local[1] = local_index(b.tag[1]);
    bond_axis(i, j, b.n);
    const double rsum = radius[i] + radius[j];
    b.frac_a = radius[i] / rsum;
    b.gap_max = separation_ > 0.0 ? separation_ * rsum : HUGE_VAL;
    if (damping_ > 0.0) {
      const Params &p = params_[b.param];
      const double meff = rmass[i] * rmass[j] / (rmass[i] + rmass[j]);
      const double ia = 0.4 * rmass[i] * radius[i] * radius[i];
      const double ib = 0.4 * rmass[j] * radius[j] * radius[j];
      const double ieff = ia * ib / (ia + ib);
      Damping &c = damping_coeffs_[k];
      c.normal = 2.0 * damping_ * std::sqrt(meff * p.kn_a);
      c.shear = 2.0 * damping_ * std::sqrt(meff * p.ks_a);
      c.twist = 2.0 * damping_ * std::sqrt(ieff * p.ks_j);
      c.bend = 2.0 * damping_ * std::sqrt(ieff * p.kn_j2);
    }
  }
  placed_ = true;
}

void FixBondTomatodem::setup(int) {
  place_bonds();
  verified_at_build_ = -1;  // atoms may have been sorted, exchanged or deleted between runs
  apply(false);
}

void FixBondTomatodem::post_force(int) { apply(true); }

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
  ends.reserve(2 * bonds_.size());
  for (size_t k = 0; k < bonds_.size(); k++) {
    const int i = local_index(bonds_[k].tag[0]), j = local_index(bonds_[k].tag[1]);
    ends.push_back(std::make_pair(i, bonds_[k].tag[1]));
    ends.push_back(std::make_pair(j, bonds_[k].tag[0]));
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

// One pass over the intact bonds in file order, LANES at a time: forces are summed in a
// fixed order, and a bond that breaks is dropped from the list in the same pass (the rest
// keep their order).
void FixBondTomatodem::apply(bool advance) {
#ifdef TOMATODEM_PASS_TIMING
  const double start_ns = PassTiming::now_ns();
  const size_t timed_bonds = bonds_.size();
#endif
  // Read once a pass rather than once a bond (the box cannot change its periodicity mid-run).
  periodic_ = domain->xperiodic || domain->yperiodic || domain->zperiodic;
  // Atoms change places (sort, exchange, deletion) only on steps that rebuild the neighbour
  // lists, and always before the rebuild; so the cached local indices need checking only
  // once after each rebuild.
  const bool verify = neighbor->ncalls != verified_at_build_;
  verified_at_build_ = neighbor->ncalls;
  const size_t count = bonds_.size();
  size_t kept = 0;
  for (size_t k = 0; k < count; k += LANES)
    step_bonds(k, static_cast<int>(std::min<size_t>(LANES, count - k)), advance, verify, kept);
  bonds_.resize(kept);
  if (!damping_coeffs_.empty()) damping_coeffs_.resize(kept);
#ifdef TOMATODEM_PASS_TIMING
  if (advance && timed_bonds > 0) {
    pass_timing.pass_ns_per_bond.push_back((PassTiming::now_ns() - start_ns) / timed_bonds);
    if (pass_timing.last_start_ns > 0.0) pass_timing.step_us.push_back(1e-3 * (start_ns - pass_timing.last_start_ns));
    pass_timing.last_start_ns = start_ns;
  }
#endif
}

// Bonds first .. first + used - 1 (used <= LANES): gathered into lanes, the law, then one
// at a time in order: breakage, forces and torques, and the bond moved to bonds_[kept++]
// (kept < first + l only after a bond broke in this pass).
// Lanes past `used` repeat the first bond and are dropped.
BOND_PASS_CLONES
void FixBondTomatodem::step_bonds(size_t first, int used, bool advance, bool verify, size_t &kept) {
  double **x = atom->x, **v = atom->v, **omega = atom->omega;
  double **f = atom->f, **torque = atom->torque;
  const int *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const bool damped = !damping_coeffs_.empty();

  BondLanes s;
  for (int l = 0; l < LANES; l++) {
    Bond &b = bonds_[first + (l < used ? l : 0)];
    // Indices change only when atoms are sorted or exchanged; the tag check catches both
    // (tags are unique among the nlocal atoms) at the cost of two loads.
    if (verify) {
      if (b.local[0] >= nlocal || tag[b.local[0]] != b.tag[0]) b.local[0] = local_index(b.tag[0]);
      if (b.local[1] >= nlocal || tag[b.local[1]] != b.tag[1]) b.local[1] = local_index(b.tag[1]);
    }
#ifdef TOMATODEM_CHECK_VERIFY
    if (tag[b.local[0]] != b.tag[0] || tag[b.local[1]] != b.tag[1]) error->all(FLERR, "UNVERIFIED STALE INDEX");
#endif
    const int i = b.local[0], j = b.local[1];
    const Params &p = params_[b.param];
    set_lane(s.d, l, separation(i, j));
    set_lane(s.va, l, load(v[i]));
    set_lane(s.vb, l, load(v[j]));
    set_lane(s.wa, l, load(omega[i]));
    set_lane(s.wb, l, load(omega[j]));
    set_lane(s.frac_a, l, b.frac_a);
    set_lane(s.kn_a, l, p.kn_a);
    set_lane(s.ks_a, l, p.ks_a);
    set_lane(s.ks_j, l, p.ks_j);
    set_lane(s.kn_j2, l, p.kn_j2);
    set_lane(s.fn, l, b.fn);
    set_lane(s.mn, l, b.mn);
    set_lane(s.ft, l, b.ft);
    set_lane(s.mt, l, b.mt);
    set_lane(s.n, l, b.n);
    if (damped) {
      const Damping &c = damping_coeffs_[first + (l < used ? l : 0)];
      set_lane(s.c_normal, l, c.normal);
      set_lane(s.c_shear, l, c.shear);
      set_lane(s.c_twist, l, c.twist);
      set_lane(s.c_bend, l, c.bend);
    }
  }

  bond_law(s, update->dt, advance, damped);

  for (int l = 0; l < used; l++) {
    Bond &bl = bonds_[first + l];  // updated in place, then moved down over broken ones
    const int i = bl.local[0], j = bl.local[1];
    const double len = lane(s.len, l);
    if (!(len > 0.0)) error->all(FLERR, "fix tomatodem/bond: bonded atoms at the same position");
    if (advance) {
      bl.fn = lane(s.fn, l);
      bl.mn = lane(s.mn, l);
      bl.ft = lane(s.ft, l);
      bl.mt = lane(s.mt, l);
      bl.n = lane(s.n, l);
      const Params &p = params_[bl.param];
      double sigma = -bl.fn * p.inv_area;
      double tau = lane(s.ft_len, l) * p.inv_area;
      if (criterion_ == STRESS) {
        sigma += lane(s.mt_len, l) * p.bend_stress;
        tau += std::fabs(bl.mn) * p.twist_stress;
      }
      const bool by_sigma = sigma > p.sigma_max, by_tau = tau > p.tau_max;
      const bool by_gap = len > bl.gap_max;
      if (by_sigma || by_tau || by_gap) {
        nbroken_type_[p.type - 1]++;
        if (!contact_) next_reneighbor = update->ntimestep + 1;
        log_break(bl, load(x[i]) + lane(s.la, l) * bl.n, sigma, tau,
                  by_sigma && by_tau ? "sigma+tau" : by_sigma ? "sigma" : by_tau ? "tau" : "separation");
        continue;
      }
    }
    const Vec3 force = lane(s.force, l);
    add_to(f[j], force);
    subtract_from(f[i], force);
    add_to(torque[j], lane(s.torque_b, l));
    subtract_from(torque[i], lane(s.torque_a, l));
    if (kept != first + l) {
      bonds_[kept] = bl;
      if (damped) damping_coeffs_[kept] = damping_coeffs_[first + l];
    }
    kept++;
  }
}

void FixBondTomatodem::log_break(const Bond &b, const Vec3 &at, double sigma, double tau,
                                 const char *which) {
  if (!breaklog_) return;
  std::fprintf(breaklog_, "%ld,%.17g,%d,%d,%d,%.17g,%.17g,%.17g,%s,%.17g,%.17g\n",
               static_cast<long>(update->ntimestep), update->get_cur_time(), params_[b.param].type, b.tag[0],
               b.tag[1], at.x, at.y, at.z, which, sigma, tau);
  std::fflush(breaklog_);
}

double FixBondTomatodem::compute_vector(int n) {
  if (n == 0) return static_cast<double>(bonds_.size());
  if (n == 1) return static_cast<double>(nbonds_ - static_cast<int>(bonds_.size()));
  if (n == 2) {
    double e = 0.0;
    for (size_t k = 0; k < bonds_.size(); k++) {
      const Bond &b = bonds_[k];
      const Params &p = params_[b.param];
      e += 0.5 * (b.fn * b.fn / p.kn_a + dot(b.ft, b.ft) / p.ks_a + b.mn * b.mn / p.ks_j +
                  dot(b.mt, b.mt) / p.kn_j2);
    }
    return e;
  }
  return nbroken_type_[n - 3];
}
