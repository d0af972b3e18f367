# Builds build/liggghts-tomatodem (repo root): Debian's libliggghts.so plus the project's
# fix styles, registered at run time by main.cpp.
#
# -O2 without -march/-mtune=native and without -ffast-math: the binary must give
# bit-identical results on every x86-64 machine of the same kind (no FMA contraction,
# no ISA-dependent vectorisation, IEEE semantics kept). The bond pass is built for SSE2 and
# for AVX and picked at start-up (target_clones in fix_bond_tomatodem.cpp); both do the same
# IEEE operations in the same order, and -ffp-contract=off keeps either from fusing a
# multiply and an add, so the results do not depend on which one runs. `make sse2` builds
# build/liggghts-tomatodem-sse2 with the SSE2 pass alone, for checking exactly that. Sources are compiled by bare
# name from their own folder so no checkout path ends up in the binary (__FILE__ in
# error messages): two checkouts of one commit build the same bytes. -Wno-psabi: GCC notes
# that 32-byte vectors would be passed differently under AVX; the fix's vectors never leave
# its own file.

ROOT     := $(abspath $(dir $(lastword $(MAKEFILE_LIST)))/..)
BUILD    := $(ROOT)/build
TARGET   := $(BUILD)/liggghts-tomatodem
SRCDIR   := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))

CXX      := mpicxx
CXXFLAGS := -DOMPI_SKIP_MPICXX -O2 -ffp-contract=off -std=c++11 -Wall -Wextra -Wno-unused-parameter -Wno-psabi -isystem /usr/include/liggghts
LDLIBS   := -lliggghts

SOURCES  := $(SRCDIR)/main.cpp $(sort $(wildcard $(SRCDIR)/fix_*.cpp))
HEADERS  := $(wildcard $(SRCDIR)/*.h)
# Identifies the build in `liggghts-tomatodem --version`: hash of every input that
# shapes the binary, in a fixed order, so equal sources give an equal stamp.
STAMPED  := $(sort $(SOURCES) $(HEADERS)) $(SRCDIR)/Makefile
SRC_SHA  := $(shell cat $(STAMPED) | sha256sum | cut -c1-64)

.PHONY: all clean sse2 timing
all: $(TARGET)
sse2: $(TARGET)-sse2
# The same binary plus a clock read around each bond pass (benchmarks/README.md).
timing: $(TARGET)-timing

$(TARGET): $(SOURCES) $(HEADERS) $(SRCDIR)/Makefile
	@mkdir -p $(BUILD)
	cd $(SRCDIR) && $(CXX) $(CXXFLAGS) -DTOMATODEM_SOURCE_SHA256='"$(SRC_SHA)"' -o $@.tmp $(notdir $(SOURCES)) $(LDLIBS)
	@# Renamed into place so runs already using the old binary are never handed a half-written file.
	mv -f $@.tmp $@

$(TARGET)-sse2: $(SOURCES) $(HEADERS) $(SRCDIR)/Makefile
	@mkdir -p $(BUILD)
	cd $(SRCDIR) && $(CXX) $(CXXFLAGS) -DTOMATODEM_SSE2_ONLY -DTOMATODEM_SOURCE_SHA256='"$(SRC_SHA)"' -o $@.tmp $(notdir $(SOURCES)) $(LDLIBS)
	mv -f $@.tmp $@

$(TARGET)-timing: $(SOURCES) $(HEADERS) $(SRCDIR)/Makefile
	@mkdir -p $(BUILD)
	cd $(SRCDIR) && $(CXX) $(CXXFLAGS) -DTOMATODEM_PASS_TIMING -DTOMATODEM_SOURCE_SHA256='"$(SRC_SHA)"' -o $@.tmp $(notdir $(SOURCES)) $(LDLIBS)
	mv -f $@.tmp $@

clean:
	rm -f $(TARGET) $(TARGET)-sse2 $(TARGET)-timing
