// Launcher: Debian's LIGGGHTS-PUBLIC 3.8.0 with the project's fix styles registered at
// run time, so no rebuild of LIGGGHTS is needed. Same command line as `liggghts`.
#include <mpi.h>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>

#include "lammps.h"
#include "input.h"
#include "modify.h"
#include "fix.h"
#include "version.h"

#include "fix_bond_tomatodem.h"

#ifndef TOMATODEM_SOURCE_SHA256
#error "build with -DTOMATODEM_SOURCE_SHA256=... (the Makefile does)"
#endif

using namespace LAMMPS_NS;

namespace {

typedef Fix *(*FixCreatorFn)(LAMMPS *, int, char **);
typedef std::map<std::string, FixCreatorFn> FixMap;

// Modify::fix_map is private and there is no API to add a style. An explicit template
// instantiation may name a private member (C++ [temp.explicit]), which gives a
// pointer-to-member without redefining keywords or editing Debian's headers.
struct FixMapTag {
  typedef FixMap *Modify::*type;
  friend type member(FixMapTag);
};
template <typename Tag, typename Tag::type M>
struct Expose {
  friend typename Tag::type member(Tag) { return M; }
};
template struct Expose<FixMapTag, &Modify::fix_map>;

template <typename T>
Fix *create_fix(LAMMPS *lmp, int narg, char **arg) { return new T(lmp, narg, arg); }

void register_project_fixes(LAMMPS *lmp) {
  FixMap &fixes = *(lmp->modify->*member(FixMapTag()));
  fixes["tomatodem/bond"] = &create_fix<FixBondTomatodem>;
}

}  // namespace

int main(int argc, char **argv) {
  // Answered before MPI/LAMMPS start so tools can identify the binary cheaply.
  if (argc == 2 && std::strcmp(argv[1], "--version") == 0) {
    std::printf("liggghts-tomatodem source-sha256 %s LIGGGHTS %s\n",
                TOMATODEM_SOURCE_SHA256, LAMMPS_VERSION);
    return 0;
  }
  MPI_Init(&argc, &argv);
  LAMMPS *lmp = new LAMMPS(argc, argv, MPI_COMM_WORLD);
  register_project_fixes(lmp);
  lmp->input->file();
  delete lmp;
  MPI_Finalize();
  return 0;
}
