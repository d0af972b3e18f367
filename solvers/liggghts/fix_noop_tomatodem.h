#ifndef TOMATODEM_FIX_NOOP_H
#define TOMATODEM_FIX_NOOP_H
#include "fix.h"
namespace LAMMPS_NS {
class FixNoopTomatodem : public Fix {
 public:
  FixNoopTomatodem(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg) {}
  int setmask() { return FixConst::POST_FORCE; }
  void post_force(int) {}
};
}
#endif
