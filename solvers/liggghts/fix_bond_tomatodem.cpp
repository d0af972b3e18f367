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
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <utility>

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "update.h"

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

const char *const BOND_FILE_MAGIC = "# tomatodem bonds v1";

inline double dot(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

inline void cross(const double *a, const double *b, double *out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

// Turns vectors perpendicular to the bond with the bond over one step: the rotation that
// carries unit vector n0 onto unit vector n1 about n0 x n1 (Rodrigues, written with the
// unnormalised axis so no division by sin), then a turn by phi about n1 as a Cayley
// rotation, which is exactly orthogonal and needs no libm (sin/cos differ in the last bit
// between libm's CPU-dependent variants); its angle 2 atan(phi/2) differs from phi by
// phi^3/12, 1e-10 relative at phi = 1e-3 rad per step.
class BondTurn {
 public:
  BondTurn(const double *n0, const double *n1, double phi) : n_(n1) {
    cross(n0, n1, k_);
    c_ = dot(n0, n1);
    inv_1pc_ = 1.0 / (1.0 + c_);
    const double t = 0.5 * phi, scale = 1.0 / (1.0 + t * t);
    cayley_c_ = (1.0 - t * t) * scale;
    cayley_s_ = 2.0 * t * scale;
  }

  void apply(double *v) const {
    double kv[3], r[3], nr[3];
    cross(k_, v, kv);
    const double kdotv = dot(k_, v) * inv_1pc_;
    for (int d = 0; d < 3; d++) r[d] = v[d] * c_ + kv[d] + k_[d] * kdotv;
    // Round-off must not leave a component along the bond.
    const double rn = dot(r, n_);
    for (int d = 0; d < 3; d++) r[d] -= rn * n_[d];
    cross(n_, r, nr);
    for (int d = 0; d < 3; d++) v[d] = cayley_c_ * r[d] + cayley_s_ * nr[d];
  }

 private:
  const double *n_;
  double k_[3], c_, inv_1pc_, cayley_c_, cayley_s_;
};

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
    : Fix(lmp, narg, arg), criterion_(STRESS), damping_(0.0), separation_(0.0), breaklog_(NULL),
      nbroken_(0) {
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

  vector_flag = 1;
  size_vector = 3 + MAX_TYPES;
  global_freq = 1;
  extvector = 0;
}

FixBondTomatodem::~FixBondTomatodem() {
  if (breaklog_) std::fclose(breaklog_);
}

int FixBondTomatodem::setmask() { return POST_FORCE; }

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
    b.type = type;
    const double kn = val[0], ks = val[1], rb = val[4];
    const double area = M_PI * rb * rb, polar = 0.5 * M_PI * rb * rb * rb * rb;
    b.kn_a = kn * area;
    b.ks_a = ks * area;
    b.ks_j = ks * polar;
    b.kn_j2 = 0.5 * kn * polar;
    b.sigma_max = val[2];
    b.tau_max = val[3];
    b.inv_area = 1.0 / area;
    b.twist_stress = rb / polar;
    b.bend_stress = 2.0 * rb / polar;
    b.fn = b.mn = 0.0;
    for (int d = 0; d < 3; d++) b.ft[d] = b.mt[d] = b.n[d] = 0.0;
    b.placed = false;
    b.broken = false;
    bonds_.push_back(b);
  }
  if (declared < 0 || static_cast<long>(bonds_.size()) != declared) {
    std::snprintf(msg, sizeof msg, "fix tomatodem/bond: bond file declares %ld bonds but lists %ld",
                  declared, static_cast<long>(bonds_.size()));
    error->all(FLERR, msg);
  }
}

void FixBondTomatodem::init() {
  if (!atom->sphere_flag || !atom->omega_flag || !atom->torque_flag || !atom->rmass_flag)
    error->all(FLERR, "fix tomatodem/bond requires atom_style sphere");
  if (atom->map_style == 0) error->all(FLERR, "fix tomatodem/bond requires atom_modify map array");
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

// Unit vector from atom i to atom j (nearest image) into n; returns their distance.
double FixBondTomatodem::bond_axis(int i, int j, double *n) {
  double **x = atom->x;
  for (int d = 0; d < 3; d++) n[d] = x[j][d] - x[i][d];
  domain->minimum_image(n);
  const double len = std::sqrt(dot(n, n));
  if (!(len > 0.0)) error->all(FLERR, "fix tomatodem/bond: bonded atoms at the same position");
  const double inv_len = 1.0 / len;
  for (int d = 0; d < 3; d++) n[d] *= inv_len;
  return len;
}

// Bonds start unstressed in the geometry of the first run, whatever their gap.
void FixBondTomatodem::place_bonds() {
  for (size_t k = 0; k < bonds_.size(); k++) {
    Bond &b = bonds_[k];
    if (b.placed) continue;
    bond_axis(local_index(b.tag[0]), local_index(b.tag[1]), b.n);
    b.placed = true;
  }
}

void FixBondTomatodem::setup(int) {
  place_bonds();
  apply(false);
}

void FixBondTomatodem::post_force(int) { apply(true); }

void FixBondTomatodem::apply(bool advance) {
  double **x = atom->x, **v = atom->v, **omega = atom->omega;
  double **f = atom->f, **torque = atom->torque;
  double *radius = atom->radius, *rmass = atom->rmass;
  const double dt = update->dt;

  for (size_t k = 0; k < bonds_.size(); k++) {
    Bond &b = bonds_[k];
    if (b.broken) continue;
    const int i = local_index(b.tag[0]), j = local_index(b.tag[1]);

    double n[3];
    const double len = bond_axis(i, j, n);
    const double la = len * radius[i] / (radius[i] + radius[j]);
    const double lb = len - la;
    double arm_a[3], arm_b[3];  // c - x_a, c - x_b
    for (int d = 0; d < 3; d++) {
      arm_a[d] = la * n[d];
      arm_b[d] = -lb * n[d];
    }

    double wa_x_arm[3], wb_x_arm[3], vrel[3], wrel[3];
    cross(omega[i], arm_a, wa_x_arm);
    cross(omega[j], arm_b, wb_x_arm);
    for (int d = 0; d < 3; d++) {
      vrel[d] = (v[j][d] + wb_x_arm[d]) - (v[i][d] + wa_x_arm[d]);
      wrel[d] = omega[j][d] - omega[i][d];
    }
    const double vn = dot(vrel, n), wn = dot(wrel, n);
    double vt[3], wt[3];
    for (int d = 0; d < 3; d++) {
      vt[d] = vrel[d] - vn * n[d];
      wt[d] = wrel[d] - wn * n[d];
    }

    if (advance) {
      const BondTurn turn(b.n, n, 0.5 * (dot(omega[i], n) + dot(omega[j], n)) * dt);
      turn.apply(b.ft);
      turn.apply(b.mt);
      for (int d = 0; d < 3; d++) b.n[d] = n[d];

      b.fn -= vn * b.kn_a * dt;
      b.mn -= wn * b.ks_j * dt;
      for (int d = 0; d < 3; d++) {
        b.ft[d] -= vt[d] * b.ks_a * dt;
        b.mt[d] -= wt[d] * b.kn_j2 * dt;
      }

      double sigma = -b.fn * b.inv_area;
      double tau = std::sqrt(dot(b.ft, b.ft)) * b.inv_area;
      if (criterion_ == STRESS) {
        sigma += std::sqrt(dot(b.mt, b.mt)) * b.bend_stress;
        tau += std::fabs(b.mn) * b.twist_stress;
      }
      const bool by_sigma = sigma > b.sigma_max, by_tau = tau > b.tau_max;
      const bool by_gap = separation_ > 0.0 && len > separation_ * (radius[i] + radius[j]);
      if (by_sigma || by_tau || by_gap) {
        b.broken = true;
        nbroken_++;
        nbroken_type_[b.type - 1]++;
        double c[3];
        for (int d = 0; d < 3; d++) c[d] = x[i][d] + arm_a[d];
        log_break(b, c, sigma, tau,
                  by_sigma && by_tau ? "sigma+tau" : by_sigma ? "sigma" : by_tau ? "tau" : "separation");
        continue;
      }
    }

    double force[3], moment[3];
    for (int d = 0; d < 3; d++) {
      force[d] = b.fn * n[d] + b.ft[d];
      moment[d] = b.mn * n[d] + b.mt[d];
    }
    if (damping_ > 0.0) {
      const double meff = rmass[i] * rmass[j] / (rmass[i] + rmass[j]);
      const double ia = 0.4 * rmass[i] * radius[i] * radius[i];
      const double ib = 0.4 * rmass[j] * radius[j] * radius[j];
      const double ieff = ia * ib / (ia + ib);
      const double cn = 2.0 * damping_ * std::sqrt(meff * b.kn_a);
      const double ct = 2.0 * damping_ * std::sqrt(meff * b.ks_a);
      const double ctw = 2.0 * damping_ * std::sqrt(ieff * b.ks_j);
      const double cbe = 2.0 * damping_ * std::sqrt(ieff * b.kn_j2);
      for (int d = 0; d < 3; d++) {
        force[d] -= cn * vn * n[d] + ct * vt[d];
        moment[d] -= ctw * wn * n[d] + cbe * wt[d];
      }
    }

    double ta[3], tb[3];
    cross(arm_a, force, ta);  // torque on a is arm_a x (-force): subtracted below
    cross(arm_b, force, tb);
    for (int d = 0; d < 3; d++) {
      f[j][d] += force[d];
      f[i][d] -= force[d];
      torque[j][d] += tb[d] + moment[d];
      torque[i][d] -= ta[d] + moment[d];
    }
  }
}

void FixBondTomatodem::log_break(const Bond &b, const double *at, double sigma, double tau,
                                 const char *which) {
  if (!breaklog_) return;
  std::fprintf(breaklog_, "%ld,%.17g,%d,%d,%d,%.17g,%.17g,%.17g,%s,%.17g,%.17g\n",
               static_cast<long>(update->ntimestep), update->get_cur_time(), b.type, b.tag[0],
               b.tag[1], at[0], at[1], at[2], which, sigma, tau);
  std::fflush(breaklog_);
}

double FixBondTomatodem::compute_vector(int n) {
  if (n == 0) return static_cast<double>(bonds_.size() - nbroken_);
  if (n == 1) return nbroken_;
  if (n == 2) {
    double e = 0.0;
    for (size_t k = 0; k < bonds_.size(); k++) {
      const Bond &b = bonds_[k];
      if (b.broken) continue;
      e += 0.5 * (b.fn * b.fn / b.kn_a + dot(b.ft, b.ft) / b.ks_a + b.mn * b.mn / b.ks_j +
                  dot(b.mt, b.mt) / b.kn_j2);
    }
    return e;
  }
  return nbroken_type_[n - 3];
}
