/* fix tomatodem/bond — bonded-particle model (EDEM "Hertz-Mindlin with bonding")

Deck syntax:
  fix ID all tomatodem/bond file BONDFILE [criterion stress|force] [damping BETA]
                                          [separation F] [contact on|off] [breaklog CSVFILE]

Needs `atom_style sphere`, `atom_modify map array`, `communicate single vel yes`, one MPI
process (bond state is a global list keyed by atom tags; domain decomposition is refused).
The fix only adds bond forces and torques. With `contact on` (the default, EDEM's model) the
pair style's Hertz contact still acts between bonded particles that overlap; with `contact
off` an intact bonded pair interacts through its bond only (YADE's CohFrict holds one
interaction per pair): the fix takes intact bonded pairs out of the granular pair style's
neighbour list after every build, and a pair whose bond breaks gets its contact back at
the next step's re-neighbouring.

Global vector f_ID[n]: [1] intact bonds, [2] broken bonds, [3] elastic energy stored in
the intact bonds (J), [3+t] broken bonds of type t (t = 1..8).
*/
#ifndef TOMATODEM_FIX_BOND_H
#define TOMATODEM_FIX_BOND_H

#include <cstdio>
#include <vector>

#include "fix.h"

namespace LAMMPS_NS {

class FixBondTomatodem : public Fix {
 public:
  FixBondTomatodem(class LAMMPS *, int, char **);
  ~FixBondTomatodem();
  int setmask();
  void init();
  void setup(int);
  void setup_pre_force(int);
  void pre_force(int);
  void post_force(int);
  double compute_vector(int);

  static const int MAX_TYPES = 8;

  // Three named components rather than T[3]: at -O2 GCC keeps these in registers, where
  // small arrays indexed in loops stay in memory. T is double, or a vector of doubles
  // holding one bond per lane (fix_bond_tomatodem.cpp).
  template <class T>
  struct V3 {
    T x, y, z;
  };
  typedef V3<double> Vec3;

 private:
  // Constants shared by every bond with the same line in the bond file (type, k_n, k_s,
  // strengths, R_b): a specimen has a handful of these, so the table stays in L1 while
  // the bond list streams past.
  struct Params {
    int type;
    // Stiffness of each mode, from k_n, k_s (N/m3), A = pi R_b^2, J = pi R_b^4 / 2:
    double kn_a, ks_a;    // k_n A, k_s A (N/m)
    double ks_j, kn_j2;   // k_s J, k_n J/2 (N m/rad)
    double sigma_max, tau_max;  // Pa
    double inv_area, twist_stress, bend_stress;  // 1/A, R_b/J, 2 R_b/J: load -> stress
  };
  // One intact bond: what every step reads and writes, 128 bytes (two cache lines).
  struct Bond {
    int tag[2];
    // Local indices of tag[0], tag[1] when last looked up; checked against atom->tag
    // each step and looked up again only when atoms were sorted or exchanged.
    int local[2];
    int param;        // index into params_
    double frac_a;    // r_a / (r_a + r_b): contact point distance from a, per unit length
    double gap_max;   // break when the centre distance exceeds this (m); inf: never
    // Elastic state of the force/moment that particle tag[1] feels (tag[0] feels the
    // opposite), kept in the bond's current frame: scalar normal parts along n (F_n < 0
    // in tension), vector tangential parts perpendicular to n.
    double fn, mn;
    Vec3 ft, mt;
    Vec3 n;  // unit vector tag[0] -> tag[1] at the previous step
  };
  // Viscous coefficients 2 beta sqrt(m* k) of the four modes, per bond; kept beside
  // bonds_ (same index) and only when damping is on, so undamped runs stream less.
  struct Damping {
    double normal, shear, twist, bend;
  };

  enum Criterion { STRESS, FORCE };

  void read_bond_file(const char *path);
  Vec3 separation(int i, int j);
  double bond_axis(int i, int j, Vec3 &n);
  void place_bonds();
  void apply(bool advance);
  void step_bonds(size_t first, int used, bool advance, bool verify, size_t &kept);
  void log_break(const Bond &b, const Vec3 &at, double sigma, double tau, const char *which);
  int local_index(int tag);
  void exclude_bonded_pairs();

  std::vector<Params> params_;
  std::vector<Bond> bonds_;  // intact bonds only, in the file's order
  std::vector<Damping> damping_coeffs_;
  bool placed_;  // bonds_ geometry taken from the particles (first setup)
  Criterion criterion_;
  double damping_;
  double separation_;  // break when distance > separation_ (r_a + r_b); 0: never
  bool contact_;       // bonded pairs also in the pair style's contact (EDEM); false: bond only
  FILE *breaklog_;
  int nbonds_;  // as read from the file
  int nbroken_type_[MAX_TYPES];
  bool periodic_;  // any periodic dimension: separation() takes the nearest image
  bigint verified_at_build_;     // neighbor->ncalls when the local indices were last checked
  bigint excluded_at_build_;     // neighbor->ncalls when bonded pairs were last taken out (contact off)
  // Intact bonds' partner tags per local atom (CSR), rebuilt with each exclusion; kept as
  // members so each rebuild reuses the storage.
  std::vector<int> partner_start_, partner_tag_;
};

}  // namespace LAMMPS_NS

#endif
