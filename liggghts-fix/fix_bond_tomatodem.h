/* fix tomatodem/bond — bonded-particle model (EDEM "Hertz-Mindlin with bonding")

Deck syntax:
  fix ID all tomatodem/bond file BONDFILE [criterion stress|force] [damping BETA]
                                          [separation F] [separation/type T F ...] [contact on|off] [point split|middle]
                                          [breaklog CSVFILE] [frames EVERY PATTERN]

Needs `atom_style sphere`, `atom_modify map array`, `communicate single vel yes`, one MPI
process (bond state is a global list keyed by atom tags; domain decomposition is refused).
The fix only adds bond forces and torques. With `contact on` (the default, EDEM's model) the
pair style's Hertz contact still acts between bonded particles that overlap; with `contact
off` an intact bonded pair interacts through its bond only (YADE's CohFrict holds one
interaction per pair): the fix takes intact bonded pairs out of the granular pair style's
neighbour list after every build, and a pair whose bond breaks gets its contact back at
the next step's re-neighbouring.

`frames EVERY PATTERN`: every EVERY steps from step 0, the intact bonds' loads as a CSV file named
PATTERN with its `*` replaced by the step (docs/frames.md: the stress ratio).

Global vector f_ID[n]: [1] intact bonds, [2] broken bonds, [3] elastic energy stored in
the intact bonds (J), [3+t] broken bonds of type t (t = 1..8).
*/
#ifndef TOMATODEM_FIX_BOND_H
#define TOMATODEM_FIX_BOND_H

#include <cstdio>
#include <cstdlib>
#include <string>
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
  // Four doubles, one bond per lane: two SSE2 registers or one AVX register.
  typedef double Wide __attribute__((vector_size(32)));
  static const int LANES = sizeof(Wide) / sizeof(double);

  // 64-byte aligned storage for the bond groups, so a group's vectors are loaded and stored
  // whole (C++11's std::allocator only guarantees 16 bytes).
  template <class T>
  struct Aligned {
    typedef T value_type;
    Aligned() {}
    template <class U>
    Aligned(const Aligned<U> &) {}
    T *allocate(size_t n);
    void deallocate(T *p, size_t) { std::free(p); }
    bool operator==(const Aligned &) const { return true; }
    bool operator!=(const Aligned &) const { return false; }
  };

 private:
  // Constants shared by every bond with the same values in the bond file (type, k_n, k_s,
  // strengths, R_b) and the same two radii: a specimen with one particle size per layer has
  // a handful of these, so the table stays in L1 while the bond list streams past. (Each
  // distinct (values, r_a, r_b) is one record, so a specimen with many sizes makes the table
  // longer and its reads scattered; the results do not depend on it.)
  struct Params {
    int type;
    // Stiffness of each mode, from k_n, k_s (N/m3), A = pi R_b^2, J = pi R_b^4 / 2:
    double kn_a, ks_a;    // k_n A, k_s A (N/m)
    double ks_j, kn_j2;   // k_s J, k_n J/2 (N m/rad)
    double sigma_max, tau_max;  // Pa
    double inv_area, twist_stress, bend_stress;  // 1/A, R_b/J, 2 R_b/J: load -> stress
    // Where c is: r_a / (r_a + r_b), |c - x_a| per unit length; with `point middle`
    // (r_a - r_b)/2, |c - x_a| - d/2. Set with the radii (place_bonds).
    double point_a;
    double gap_max;  // break when the centre distance exceeds this (m); inf: never
  };
  // What the pass reads of a Params record, as aligned rows of four, so that the records
  // of a group's four bonds turn into lanes by a 4x4 transpose.
  struct LaneParams {
    Wide law;       // k_n A, k_s J, k_s A dt, k_n J/2 dt (the products the law takes, formed once a pass)
    Wide strength;  // 1/A, 2 R_b/J, R_b/J, sigma_max
    Wide limits;    // tau_max, point_a, gap_max, unused
  };
  // Four consecutive bonds of the list, one per lane, each field of the law stored as one
  // vector: the pass loads and stores the state four bonds at a time. The whole list streams
  // through the cache every step, so a group holds only what the pass reads on every step:
  // 416 bytes, 104 a bond. What follows from the radii (where the contact point is, the
  // separation limit) is in Params, and the atom tags live apart (BondTags).
  struct BondGroup {
    // Elastic state of the force/moment that particle tag[1] feels (tag[0] feels the
    // opposite), kept in the bond's current frame: scalar normal parts along n (F_n < 0
    // in tension), vector tangential parts perpendicular to n.
    Wide fn, mn;
    V3<Wide> ft, mt;
    V3<Wide> n;       // unit vector a -> b at the previous step
    // Local indices of atoms a, b (BondTags) when last looked up; checked against atom->tag
    // after each neighbour-list build and looked up again only when atoms were sorted or exchanged.
    int local[2][LANES];
    int param[LANES];  // index into params_
    // Bit l: lane l holds no intact bond (it broke since the last compaction, or it pads the
    // last group). Its forces are not added and it is dropped at the next compaction.
    int dead;
  };
  // The atom tags of a group's bonds, tag[0] = a and tag[1] = b; beside groups_ (same
  // index), read only on breaks, neighbour-list builds and output.
  struct BondTags {
    int tag[2][LANES];
  };
  // Viscous coefficients 2 beta sqrt(m* k) of the four modes, per bond; kept beside
  // groups_ (same index) and only when damping is on, so undamped runs stream less.
  struct DampingGroup {
    Wide normal, shear, twist, bend;
  };

  enum Criterion { STRESS, FORCE };

  void read_bond_file(const char *path);
  Vec3 separation(int i, int j);
  double bond_axis(int i, int j, Vec3 &n);
  void place_bonds();
  void set_lane_params();
  void check_local_indices();
  void apply(bool advance);
  void step_bonds(bool advance);
  template <bool ADVANCE, bool DAMPED>
  void pass_groups();
  void write_frame();
  // Calls f(slot, Params, F_n, F_t, M_n, M_t) for each intact bond in list order.
  template <class F>
  void each_intact_bond(F f) const;
  void log_break(int param, int tag_a, int tag_b, const Vec3 &at, double sigma, double tau, const char *which);
  int local_index(int tag);
  void exclude_bonded_pairs();

  std::vector<Params> params_;
  std::vector<LaneParams, Aligned<LaneParams> > lane_params_;
  // Intact bonds in the file's order, LANES a group; broken ones stay as dead lanes until
  // the next compaction (check_local_indices), so the others keep their order.
  std::vector<BondGroup, Aligned<BondGroup> > groups_;
  std::vector<BondTags> tags_;
  std::vector<DampingGroup, Aligned<DampingGroup> > damping_groups_;
  size_t slots_;   // lanes in use, intact or dead: the bonds left at the last compaction
  size_t intact_;  // intact bonds
  bool placed_;  // bond geometry taken from the particles (first setup)
  Criterion criterion_;
  double damping_;
  double separation_;  // break when distance > separation_ (r_a + r_b); 0: never
  double separation_type_[MAX_TYPES];  // `separation/type`: a type's own factor; < 0: separation_
  bool contact_;       // bonded pairs also in the pair style's contact (EDEM); false: bond only
  bool middle_;        // contact point in the middle of the overlap or gap (`point middle`), not split by radius
  FILE *breaklog_;
  bigint frame_every_;          // `frames EVERY`; 0: no bond frames
  std::string frame_pattern_;   // file name with one '*' for the step
  // Centre distance of each bond at its first setup, in list order like groups_ (compacted
  // with it); kept only with frames, for the separation rule's share of the stress ratio.
  std::vector<double> rest_length_;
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
