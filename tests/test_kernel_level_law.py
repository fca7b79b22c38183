"""The level-face contact law ``contact_laws.level_contact_terms`` gives the same numbers as the general
``contact_laws.contact_terms`` for the terrain normal ``(nx, nz) = (+0.0, 1.0)`` and ``(-0.0, 1.0)``.

Why: the kernel takes the level law for every contact whose normal compares equal to ``(0, 1)`` (``-0.0 == 0.0``,
so both signed zeros), nearly all the shoe contacts. The level law leaves out the products by 0 and 1, and its
docstring promises the results are the same numbers. This file checks that promise on a few thousand random
contacts drawn around the Table 2 constants (``parameters.ContactLaw``, ``TILE``, ``CONCRETE``). The draws reach
every branch of the law: separation (``f_n <= 0``), stick, slip against and along the sliding speed, a FREE contact
(``xi`` reset), ``xi`` of either sign and zero, the exponents' fast paths and the general power, several length
units, and zero and non-zero accumulators. A separate test asserts that each branch was reached, so a change in the
draws cannot leave a branch untested without notice.

"The same numbers" means ``==`` on every float (``+0.0 == -0.0`` counts as equal) and on the contact state. Both
functions are numba ``njit`` functions, called here from Python: compiled on their own, without the kernel's
fast-math flags.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import NamedTuple

import numpy as np
import pytest

from crawler_gym.physics.contact_laws import contact_terms, level_contact_terms, normal_law
from crawler_gym.physics.layout import FREE, SLIP, STICK
from crawler_gym.physics.parameters import CONCRETE, DEFAULT_PARAMS, TILE, ContactLaw, MotorLimits

LAW = ContactLaw()
DT = DEFAULT_PARAMS.dt  # Sec. 4: 1 ms
V_BELT = MotorLimits().max_speed  # belt top speed [m/s]: the scale of the shoe velocities
N_CASES = 4000
SEED = 20240607
#: The 16 outputs of both functions, in order.
OUT_NAMES = ("fn", "ft", "xi", "state", "fx", "fz", "tq", "m00", "m01", "m02", "m11", "m12", "m22", "prx", "prz", "prt")
#: The branches the draws must reach, with the least number of draws each.
MIN_PER_BRANCH = 100


class Contact(NamedTuple):
    """The arguments of ``level_contact_terms``: the general function's without ``nx, nz``."""

    depth: float
    rx: float
    rz: float
    pvx: float
    pvz: float
    xi: float
    state: int
    pexp: float
    mus: float
    mud: float
    k: float
    bd: float
    nexp: float
    unit: float
    dt: float
    fx: float
    fz: float
    tq: float
    m00: float
    m01: float
    m02: float
    m11: float
    m12: float
    m22: float
    prx: float
    prz: float
    prt: float


def _level(c: Contact) -> tuple:
    return level_contact_terms(*c)


def _general(c: Contact, nx: float, nz: float = 1.0) -> tuple:
    return contact_terms(c.depth, nx, nz, *c[1:])


def _log_uniform(rng: np.random.Generator, low: float, high: float) -> float:
    return float(math.exp(rng.uniform(math.log(low), math.log(high))))


def _draw(rng: np.random.Generator) -> Contact:
    """One random contact; the mixtures are chosen so that each branch of the law gets a good share."""
    # Depth: up to 5 cm, log-uniform (from a tenth of a micrometre to a deep press).
    depth = _log_uniform(rng, 1e-7, 0.05)
    # Shoe velocity: belt-speed sized (closing, or separating fast: a large positive normal speed), or quasi-static:
    # speeds of the order of the depth times k / b (~0.7 / s), where a spring beyond the Coulomb bound outweighs the
    # dampers (slip along the sliding speed). Exact signed zeros reach the ``fsgn * vt == 0`` edge of the slip test.
    u = rng.uniform()
    if u < 0.4:
        pvx, pvz = (float(v) for v in depth * LAW.k / LAW.b * rng.normal(0.0, 0.5, 2))
    elif u < 0.65:
        pvx, pvz = float(rng.normal(0.0, V_BELT)), float(rng.uniform(0.2, 10.0 * V_BELT))
    else:
        pvx, pvz = float(rng.normal(0.0, V_BELT)), -abs(float(rng.normal(0.0, V_BELT)))
    u = rng.uniform()
    if u < 0.04:
        pvx = 0.0
    elif u < 0.06:
        pvx = -0.0
    # Tangential displacement: zero (both signs) or of either sign, sized relative to the depth so that the spring
    # lands on both sides of the Coulomb bound.
    u = rng.uniform()
    if u < 0.12:
        xi = 0.0
    elif u < 0.16:
        xi = -0.0
    else:
        size = _log_uniform(rng, 1e-3, 1.0) if rng.uniform() < 0.5 else float(rng.uniform(0.5, 4.0))
        xi = float(rng.choice((-1.0, 1.0))) * depth * size
    state = int(rng.choice((FREE, STICK, SLIP)))
    # Exponents: Table 2's (p_ground, p_wall; n) and others that take the general power (0.83: a blend of the
    # corner's; n = 1.2; n = 1.0: the x**1 and x**0 fast paths).
    pexp = float(rng.choice((LAW.p_ground, LAW.p_wall, 0.83)))
    nexp = float(rng.choice((LAW.n, 1.2, 1.0)))
    unit = float(rng.choice((LAW.length_unit, 0.01, 1e-3)))
    u = rng.uniform()
    if u < 0.3:
        mus, mud = TILE.mu_s, TILE.mu_d
    elif u < 0.6:
        mus, mud = CONCRETE.mu_s, CONCRETE.mu_d
    else:
        mus = float(rng.uniform(0.05, 1.5))
        mud = mus * float(rng.uniform(0.1, 1.0))
    k = LAW.k * _log_uniform(rng, 0.25, 4.0)
    bd = 0.0 if rng.uniform() < 0.05 else LAW.b * _log_uniform(rng, 0.25, 4.0)
    rx = float(rng.uniform(-0.4, 0.4))  # contact point relative to the CG (a 0.66 m crawler)
    rz = float(rng.uniform(-0.2, 0.1))
    if rng.uniform() < 0.5:
        acc = [0.0] * 12
    else:  # a contact later in the substep's sum: accumulators of mixed sign and size
        acc = [float(v) for v in rng.normal(0.0, 1.0, 12) * 10.0 ** rng.uniform(-2.0, 5.0, 12)]
    return Contact(depth, rx, rz, pvx, pvz, xi, state, pexp, mus, mud, k, bd, nexp, unit, DT, *acc)


def _branch(c: Contact, general_out: tuple) -> str:
    """The branch of the law that ``c`` took, read from the general function's outputs."""
    fn, ft, _, new_state = general_out[:4]
    if fn <= 0.0:
        return "separating"
    if new_state == STICK:
        return "stick"
    assert new_state == SLIP
    return "slip_opposing" if math.copysign(1.0, ft) * c.pvx < 0.0 else "slip_along"


@pytest.fixture(scope="module")
def contacts() -> list[Contact]:
    rng = np.random.default_rng(SEED)
    return [_draw(rng) for _ in range(N_CASES)]


def _xi_kind(xi: float) -> str:
    if xi == 0.0:
        return "-0" if math.copysign(1.0, xi) < 0.0 else "+0"
    return "-" if xi < 0.0 else "+"


def test_draws_reach_every_branch(contacts: list[Contact]) -> None:
    """Each branch of the law is reached at least ``MIN_PER_BRANCH`` times, and within each branch every option of
    the draw that can reach it at least 5 times. (A contact slips only with a displacement on entry: a FREE one, or
    one at ``xi = 0``, has no spring force and sticks.)"""
    outs = [_general(c, 0.0) for c in contacts]
    for c, out in zip(contacts, outs, strict=True):
        assert all(math.isfinite(v) for v in out), f"non-finite output {out} for {c}"
    branches = [_branch(c, out) for c, out in zip(contacts, outs, strict=True)]
    count = Counter(branches)
    assert set(count) == {"separating", "stick", "slip_opposing", "slip_along"}, count
    for name, n in count.items():
        assert n >= MIN_PER_BRANCH, f"branch {name}: {n} draws (< {MIN_PER_BRANCH}); {count}"
    common = {
        "pexp": (lambda c: c.pexp, {LAW.p_ground, LAW.p_wall, 0.83}),
        "nexp": (lambda c: c.nexp, {LAW.n, 1.2, 1.0}),
        "unit": (lambda c: c.unit, {LAW.length_unit, 0.01, 1e-3}),
        "accumulators non-zero": (lambda c: any(c[15:]), {False, True}),
    }
    every_entry = {
        "state": (lambda c: c.state, {FREE, STICK, SLIP}),
        "xi": (lambda c: _xi_kind(c.xi), {"+", "-", "+0", "-0"}),
    }
    slip_entry = {
        "state": (lambda c: c.state, {STICK, SLIP}),
        "xi": (lambda c: _xi_kind(c.xi), {"+", "-"}),
    }
    expected = {
        "separating": {**common, **every_entry},
        "stick": {**common, **every_entry},
        "slip_opposing": {**common, **slip_entry},
        "slip_along": {**common, **slip_entry},
    }
    for name, options in expected.items():
        rows = [c for c, b in zip(contacts, branches, strict=True) if b == name]
        for opt, (key, values) in options.items():
            seen = Counter(key(c) for c in rows)
            assert set(seen) == values, f"branch {name}, {opt}: {dict(seen)}, expected the values {values}"
            assert min(seen.values()) >= 5, f"branch {name}, {opt}: {dict(seen)}"
    for name in ("separating", "stick"):  # FREE with a non-zero displacement: the reset changes the result
        resets = sum(c.state == FREE and c.xi != 0.0 for c, b in zip(contacts, branches, strict=True) if b == name)
        assert resets >= 10, f"branch {name}: {resets} FREE resets of a non-zero xi"
    # The slip test's edge fsgn * vt == 0 (no sliding speed) lands in "slip_along".
    assert sum(c.pvx == 0.0 for c, b in zip(contacts, branches, strict=True) if b == "slip_along") >= 2


@pytest.mark.parametrize(("nx", "sign"), [(0.0, 1.0), (-0.0, -1.0)], ids=["nx=+0.0", "nx=-0.0"])
def test_level_law_equals_general_law(contacts: list[Contact], nx: float, sign: float) -> None:
    """``level_contact_terms(c) == contact_terms(c with normal (nx, 1))`` output by output, for every draw."""
    assert math.copysign(1.0, nx) == sign  # the signed zero is the one the id says
    failures = []
    for i, c in enumerate(contacts):
        lvl = _level(c)
        gen = _general(c, nx)
        assert len(lvl) == len(gen) == len(OUT_NAMES)
        bad = [j for j in range(len(OUT_NAMES)) if lvl[j] != gen[j]]
        if bad:
            diffs = ", ".join(f"[{j}] {OUT_NAMES[j]}: level {lvl[j]!r} != general {gen[j]!r}" for j in bad)
            failures.append(f"case {i}: {diffs}; inputs nx={nx!r}, {c}")
    assert not failures, f"{len(failures)} of {len(contacts)} cases differ:\n" + "\n".join(failures[:5])


def test_level_law_equals_general_law_at_negative_zero_normal() -> None:
    """One Table 2 shoe contact per branch with the general function given ``nx = -0.0`` exactly."""
    nx = -0.0
    assert math.copysign(1.0, nx) == -1.0
    base = dict(
        depth=2e-3,
        rx=0.12,
        rz=-0.09,
        pvx=0.0,
        pvz=0.0,
        xi=0.0,
        state=STICK,
        pexp=LAW.p_ground,
        mus=TILE.mu_s,
        mud=TILE.mu_d,
        k=LAW.k,
        bd=LAW.b,
        nexp=LAW.n,
        unit=LAW.length_unit,
        dt=DT,
        fx=-3.0,
        fz=120.0,
        tq=-0.0,
        m00=0.0,
        m01=-0.0,
        m02=1.5,
        m11=2e4,
        m12=-7.0,
        m22=0.25,
        prx=0.0,
        prz=-1e-3,
        prt=0.0,
    )
    cases = {
        "separating": Contact(**{**base, "depth": 1e-5, "pvz": 0.5}),
        # The edge f_n == 0 exactly (the test is f_n <= 0): powers of two and k = 0.75 b, so that
        # k d^1.5 == b d^1.5 v_n with v_n = 0.75 without rounding.
        "separating, f_n == 0 exactly": Contact(
            **{**base, "depth": 2.0**-12, "pexp": 1.5, "k": 11_250.0, "bd": 15_000.0, "pvz": 0.75, "xi": 1e-5}
        ),
        "stick": Contact(**{**base, "xi": 1e-5, "pvx": 0.01}),
        "slip_opposing": Contact(**{**base, "xi": -3e-3, "pvx": -0.2}),
        "slip_along": Contact(**{**base, "xi": -3e-3, "pvx": 1e-3, "state": SLIP}),
        "slip_along, no sliding speed": Contact(**{**base, "xi": 3e-3, "pvx": -0.0, "state": SLIP}),
    }
    # The edge case sits on the edge in the law itself (its unclamped f_n is exactly 0), not just in a hand sum.
    edge = cases["separating, f_n == 0 exactly"]
    assert normal_law(edge.depth, edge.pvz, edge.pexp, edge.k, edge.bd, edge.nexp, 1.0 / edge.unit)[0] == 0.0
    for name, c in cases.items():
        gen = _general(c, nx)
        assert _branch(c, gen) == name.split(",")[0], f"{name}: took branch {_branch(c, gen)}"
        lvl = _level(c)
        bad = [j for j in range(len(OUT_NAMES)) if lvl[j] != gen[j]]
        assert not bad, f"{name}: outputs {[OUT_NAMES[j] for j in bad]} differ: level {lvl} != general {gen}; {c}"
