"""Two-particle bond scenarios, described once for every solver.

Geometry shared by all scenarios: two equal spheres of radius r, particle 1 centred at the
origin, particle 2 at (2r + gap, 0, 0). The bond axis is +x and the bond's contact point is
the midpoint (r + gap/2, 0, 0). The gap keeps the spheres from touching, so the only force
between them is the bond's. A bond is made at t = 0, unstressed in this geometry.

Either particle 1 is held (zero velocity and spin, not integrated) and particle 2 moves as
a prescribed rigid body -- the closed-form stiffness and strength checks -- or both move
freely from given velocities and spins (momentum conservation). A held scenario may go on
with a second phase in which both particles are carried together as one rigid body: the
loaded bond must turn with them (objectivity). A backend implements
``run_two_particle(scenario, workdir) -> TwoParticleResult`` in
``tomatodem/solvers/<solver>/twobody.py``; :func:`run_two_particle` picks it by name.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

Vec3 = tuple[float, float, float]

CRITERIA = ("stress", "force")
BOND_POINTS = ("split", "middle")


@dataclass(frozen=True)
class BondSpec:
    """One bond of the EDEM model (docs/bond-model.md)."""

    kn_N_m3: float
    ks_N_m3: float
    sigma_max_Pa: float
    tau_max_Pa: float
    radius_m: float
    bond_type: int = 3  # xylem_xylem

    @property
    def area_m2(self) -> float:
        return math.pi * self.radius_m**2

    @property
    def polar_m4(self) -> float:
        return 0.5 * math.pi * self.radius_m**4


@dataclass(frozen=True)
class RigidMotion:
    """Prescribed motion of particle 2: translation at ``velocity_m_s``, or rotation at
    ``angular_velocity_rad_s`` about the line through ``centre_m`` (never both)."""

    velocity_m_s: Vec3 = (0.0, 0.0, 0.0)
    angular_velocity_rad_s: Vec3 = (0.0, 0.0, 0.0)
    centre_m: Vec3 = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if any(self.velocity_m_s) and any(self.angular_velocity_rad_s):
            raise ValueError("a RigidMotion translates or rotates, not both")

    @property
    def rotates(self) -> bool:
        return any(self.angular_velocity_rad_s)


@dataclass(frozen=True)
class TwoParticleScenario:
    name: str
    bond: BondSpec
    criterion: str             # "stress" (moments count) or "force" (YADE's rule)
    timestep_s: float
    steps: int
    output_every: int          # steps between samples; step 0 is always sampled
    particle_radius_m: float = 3.75e-4
    radius2_m: float | None = None     # particle 2's radius; None: the same as particle 1's
    bond_point: str = "split"          # LIGGGHTS's contact point (fix keyword `point`): "split" by
                                       # radius or "middle" of the gap; YADE's is always the middle
    density_kg_m3: float = 960.5
    gap_m: float = 5.0e-5
    damping_ratio: float = 0.0
    separation_factor: float = 0.0     # > 0: the bond also breaks once the centre distance
                                       # exceeds this factor times r1 + r2 (contact spheres part)
    separation_of_type: tuple[int, float] | None = None   # (bond type, factor): that type's own
                                       # separation factor (LIGGGHTS's `separation/type`)
    driven: RigidMotion | None = None   # None: both particles free
    carried: RigidMotion | None = None  # after `steps`, both particles move rigidly ...
    carried_steps: int = 0              # ... for this many more steps
    initial_velocity_m_s: tuple[Vec3, Vec3] = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    initial_angular_velocity_rad_s: tuple[Vec3, Vec3] = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def __post_init__(self):
        if self.criterion not in CRITERIA:
            raise ValueError(f"criterion must be one of {CRITERIA}, got {self.criterion!r}")
        if self.bond_point not in BOND_POINTS:
            raise ValueError(f"bond_point must be one of {BOND_POINTS}, got {self.bond_point!r}")
        if self.steps < 1 or self.output_every < 1:
            raise ValueError("steps and output_every must be >= 1")
        if (self.carried is None) != (self.carried_steps == 0) or (self.carried and not self.driven):
            raise ValueError("a carried phase needs carried_steps >= 1 and a driven phase before it")

    @property
    def parting_factor(self) -> float:
        """The separation factor the scenario's bond breaks at: its type's own, if given."""
        if self.separation_of_type and self.separation_of_type[0] == self.bond.bond_type:
            return self.separation_of_type[1]
        return self.separation_factor

    @property
    def radii_m(self) -> tuple[float, float]:
        return self.particle_radius_m, self.particle_radius_m if self.radius2_m is None else self.radius2_m

    @property
    def centre_distance_m(self) -> float:
        return sum(self.radii_m) + self.gap_m

    @property
    def contact_point_m(self) -> Vec3:
        """Where the bond acts (fix tomatodem/bond's conventions): split by radius, or the middle
        of the gap; the same for equal spheres."""
        r1, r2 = self.radii_m
        d = self.centre_distance_m
        return (0.5 * (d + r1 - r2) if self.bond_point == "middle" else d * r1 / (r1 + r2), 0.0, 0.0)

    @property
    def positions_m(self) -> tuple[Vec3, Vec3]:
        return ((0.0, 0.0, 0.0), (self.centre_distance_m, 0.0, 0.0))


def motion_context(m: RigidMotion | None) -> dict | None:
    """A prescribed motion as template data: a velocity, or a turn about ``centre`` with its
    unit axis, rate (rad/s) and the period of one full turn (what LIGGGHTS' fix move takes)."""
    if m is None:
        return None
    if not m.rotates:
        return {"rotates": False, "velocity": m.velocity_m_s}
    w = np.asarray(m.angular_velocity_rad_s, dtype=float)
    rate = float(np.linalg.norm(w))
    return {"rotates": True, "centre": m.centre_m, "axis": tuple(float(c) for c in w / rate),
            "rate": rate, "period": 2.0 * math.pi / rate}


def kinematics_context(scenario: "TwoParticleScenario") -> dict:
    """The template data every solver's two-particle deck needs: where the pair starts, how it
    moves (a held pair starts at rest), the time step and the sampling."""
    held = scenario.driven is not None
    rest = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    return {
        "p1": scenario.positions_m[0], "p2": scenario.positions_m[1], "density": scenario.density_kg_m3,
        "v0": rest if held else scenario.initial_velocity_m_s,
        "w0": rest if held else scenario.initial_angular_velocity_rad_s,
        "motion": motion_context(scenario.driven), "carried": motion_context(scenario.carried),
        "carried_steps": scenario.carried_steps,
        "dt": scenario.timestep_s, "every": scenario.output_every, "steps": scenario.steps,
    }


@dataclass
class TwoParticleResult:
    """Samples of both particles, shape (samples, 2, 3) for vectors; index 0 = particle 1."""

    step: np.ndarray
    time_s: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    angular_velocity_rad_s: np.ndarray
    force_N: np.ndarray        # total force on each particle at the sample
    torque_N_m: np.ndarray
    mass_kg: np.ndarray        # (2,)
    radius_m: np.ndarray       # (2,)
    bonds_intact: np.ndarray   # (samples,)
    bond_energy_J: np.ndarray  # (samples,) elastic energy stored in the bond

    @property
    def inertia_kg_m2(self) -> np.ndarray:
        return 0.4 * self.mass_kg * self.radius_m**2

    def kinetic_energy_J(self) -> np.ndarray:
        trans = 0.5 * np.einsum("p,spk,spk->s", self.mass_kg, self.velocity_m_s, self.velocity_m_s)
        rot = 0.5 * np.einsum("p,spk,spk->s", self.inertia_kg_m2, self.angular_velocity_rad_s,
                              self.angular_velocity_rad_s)
        return trans + rot

    def linear_momentum(self) -> np.ndarray:
        return np.einsum("p,spk->sk", self.mass_kg, self.velocity_m_s)

    def angular_momentum(self) -> np.ndarray:
        """About the origin: orbital m x × v plus spin I ω, summed over both particles."""
        orbital = np.cross(self.position_m, self.velocity_m_s) * self.mass_kg[None, :, None]
        spin = self.angular_velocity_rad_s * self.inertia_kg_m2[None, :, None]
        return (orbital + spin).sum(axis=1)


# --- the scenarios of tests/test_bond_closed_forms.py -------------------------------------

# The paper's xylem-xylem bond (Table 1 centre point, x21 bond radius).
PAPER_BOND = BondSpec(kn_N_m3=2.0e8, ks_N_m3=1.3e8, sigma_max_Pa=4.0e7, tau_max_Pa=3.2e7, radius_m=3.25e-4)
# Stiff and weak, so that breakage happens at strains of ~1e-3 where the closed forms
# (small-displacement) hold to far better than the 1 % they are checked to.
BRITTLE_BOND = BondSpec(kn_N_m3=2.0e11, ks_N_m3=1.3e11, sigma_max_Pa=4.0e5, tau_max_Pa=3.2e5, radius_m=3.25e-4)

DT = 1.0e-6


def axial(bond: BondSpec = PAPER_BOND, criterion: str = "stress", displacement_m: float = 8e-7,
          steps: int = 1000, name: str = "axial") -> TwoParticleScenario:
    """Particle 2 pulled away along the bond axis."""
    v = displacement_m / (steps * DT)
    return TwoParticleScenario(name, bond, criterion, DT, steps, max(1, steps // 100),
                               driven=RigidMotion(velocity_m_s=(v, 0.0, 0.0)))


def shear(bond: BondSpec = PAPER_BOND, criterion: str = "stress", displacement_m: float = 8e-7,
          steps: int = 1000, name: str = "shear") -> TwoParticleScenario:
    """Particle 2 slid across the bond axis (+y) without spinning."""
    v = displacement_m / (steps * DT)
    return TwoParticleScenario(name, bond, criterion, DT, steps, max(1, steps // 100),
                               driven=RigidMotion(velocity_m_s=(0.0, v, 0.0)))


def twist(bond: BondSpec = PAPER_BOND, criterion: str = "stress", angle_rad: float = 1e-3,
          steps: int = 1000, name: str = "twist") -> TwoParticleScenario:
    """Particle 2 spun about the bond axis through its own centre."""
    base = TwoParticleScenario(name, bond, criterion, DT, steps, max(1, steps // 100))
    w = angle_rad / (steps * DT)
    return replace(base, driven=RigidMotion(angular_velocity_rad_s=(w, 0.0, 0.0), centre_m=base.positions_m[1]))


def bend(bond: BondSpec = PAPER_BOND, criterion: str = "stress", angle_rad: float = 1e-3,
         steps: int = 1000, name: str = "bend") -> TwoParticleScenario:
    """Particle 2 rolled about +z through the contact point: no relative velocity at the
    contact point, so the bond sees pure bending."""
    base = TwoParticleScenario(name, bond, criterion, DT, steps, max(1, steps // 100))
    w = angle_rad / (steps * DT)
    return replace(base, driven=RigidMotion(angular_velocity_rad_s=(0.0, 0.0, w), centre_m=base.contact_point_m))


def to_break(kind: str, criterion: str, bond: BondSpec = BRITTLE_BOND, steps_to_break: int = 2000,
             overshoot: float = 2.0) -> TwoParticleScenario:
    """Load in one mode at a constant rate that reaches the mode's strength -- the first
    criterion of the stress rule that the mode feeds -- after ``steps_to_break`` steps,
    and keep loading to ``overshoot`` times that. Sampled every step."""
    R = bond.radius_m
    if kind == "tension":
        limit = bond.sigma_max_Pa / bond.kn_N_m3  # displacement
        make = axial
    elif kind == "shear":
        limit = bond.tau_max_Pa / bond.ks_N_m3
        make = shear
    elif kind == "bend":  # 2 M R / J = sigma_max with M = kn (J/2) theta
        limit = bond.sigma_max_Pa / (bond.kn_N_m3 * R)
        make = bend
    elif kind == "twist":  # M R / J = tau_max with M = ks J theta
        limit = bond.tau_max_Pa / (bond.ks_N_m3 * R)
        make = twist
    else:
        raise ValueError(f"unknown loading {kind!r}")
    steps = int(round(overshoot * steps_to_break))
    amount = overshoot * limit
    s = make(bond=bond, criterion=criterion, steps=steps, name=f"break-{kind}-{criterion}",
             **({"angle_rad": amount} if kind in ("bend", "twist") else {"displacement_m": amount}))
    return replace(s, output_every=1)


def then_turned(first: TwoParticleScenario, axis: Vec3, angle_rad: float = 0.5 * math.pi,
                steps: int = 2000) -> TwoParticleScenario:
    """``first`` (a held scenario), then both particles turned together by ``angle_rad``
    about ``axis`` (unit vector) through the contact point: the bond's force and moment
    must turn by the same rotation and keep their size."""
    rate = angle_rad / (steps * DT)
    w = tuple(rate * c for c in axis)
    return replace(first, name=f"{first.name}-then-turned",
                   carried=RigidMotion(angular_velocity_rad_s=w, centre_m=first.contact_point_m),
                   carried_steps=steps)


def free_pair(seed: int = 20240607, steps: int = 20000, speed_m_s: float = 1e-2,
              spin_rad_s: float = 20.0, bond: BondSpec = PAPER_BOND) -> TwoParticleScenario:
    """Both particles free with random velocities and spins drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    vel = rng.normal(scale=speed_m_s, size=(2, 3))
    spin = rng.normal(scale=spin_rad_s, size=(2, 3))
    as_vecs = lambda a: tuple(tuple(float(c) for c in row) for row in a)  # noqa: E731
    return TwoParticleScenario(f"free-pair-{seed}", bond, "stress", DT, steps, steps // 200,
                               initial_velocity_m_s=as_vecs(vel),
                               initial_angular_velocity_rad_s=as_vecs(spin))


def run_two_particle(solver: str, scenario: TwoParticleScenario, workdir: Path) -> TwoParticleResult:
    """Run ``scenario`` with ``solver`` in ``workdir`` (created if needed)."""
    backend = importlib.import_module(f"tomatodem.solvers.{solver}.twobody")
    Path(workdir).mkdir(parents=True, exist_ok=True)
    return backend.run_two_particle(scenario, Path(workdir))
