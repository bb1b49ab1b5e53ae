"""Static verification against the paper's closed forms and classical solutions (§6.1)."""

import math

import numpy as np
import pytest

from ancf_ufl import (
    TABLE1,
    Bar,
    BeamModel,
    ConvergenceError,
    Material,
    RectangularSection,
    StaticSolver,
)
from ancf_ufl import analytic as an

from .conftest import matrix_info

SEC = RectangularSection(0.02, 0.02)
EI = TABLE1.E * SEC.I


def cantilever(el, nel, force, linear=True, section=SEC, material=TABLE1, L=1.0, poisson="zero"):
    m = BeamModel([Bar((0, 0), (L, 0), nel)], el, material, section, poisson=poisson)
    m.clamp(0, 0.0)
    m.add_force(0, 1.0, (0.0, -force))
    s = StaticSolver(m, linear=linear, initial_increment=0.2)
    s.solve()
    return m, s


@pytest.mark.mpi
def test_table2_nonlocking_one_element_is_eq40():
    m, _ = cantilever("nonlocking", 1, 1.0)
    ref = an.tip_deflection_nonlocking_1el(1.0, 1.0, TABLE1.E, SEC.I, 0.02)
    assert ref == pytest.approx(0.125025, abs=1e-9)
    assert -m.value(0, 1.0)[1] == pytest.approx(ref, rel=1e-9)


@pytest.mark.mpi
def test_table2_classical_one_element_locks_as_eq39():
    m, _ = cantilever("classical", 1, 1.0)
    d = -m.value(0, 1.0)[1]
    ref = an.tip_deflection_classical_1el(1.0, 1.0, TABLE1.E, SEC.I, 0.02)
    # Eq. 39's bending part F L^3/(4EI) is reproduced exactly; its shear part
    # (16 h^2/108) differs from the element's F L/(G A) (18 h^2/108) by 3e-5 of the total
    assert d == pytest.approx(ref, rel=5e-5)
    assert d == pytest.approx(1 / (4 * EI) + 1 / (TABLE1.E / 2 * SEC.area), rel=1e-9)
    assert 1 - d / an.tip_deflection_euler(1, 1, TABLE1.E, SEC.I) == pytest.approx(0.25, abs=1e-3)


@pytest.mark.mpi
def test_refinement_converges_to_timoshenko_second_order_for_classical():
    timo = an.tip_deflection_timoshenko(1.0, 1.0, TABLE1.E, SEC.I, TABLE1.E / 2, SEC.area)
    errs = []
    for n in (1, 2, 4, 8):
        m, _ = cantilever("classical", n, 1.0)
        errs.append(abs(-m.value(0, 1.0)[1] - timo) / timo)
        mn, _ = cantilever("nonlocking", n, 1.0)
        assert -mn.value(0, 1.0)[1] == pytest.approx(timo, rel=1e-9)
    rates = [math.log2(errs[i] / errs[i + 1]) for i in range(3)]
    assert errs[-1] < 4e-3
    assert all(abs(r - 2.0) < 0.05 for r in rates)


@pytest.mark.parametrize("el,nel,tol", [("nonlocking", 1, 1e-9), ("classical", 16, 2e-3)])
def test_thick_beam_timoshenko(el, nel, tol):
    """h/L = 0.25: shear is 3 % of the deflection; the element's G = E/2, k = 1."""
    sec = RectangularSection(0.25, 0.25)
    m, _ = cantilever(el, nel, 1000.0, section=sec)
    timo = an.tip_deflection_timoshenko(1000.0, 1.0, TABLE1.E, sec.I, TABLE1.E / 2, sec.area)
    euler = an.tip_deflection_euler(1000.0, 1.0, TABLE1.E, sec.I)
    assert (timo - euler) / timo > 0.03
    assert -m.value(0, 1.0)[1] == pytest.approx(timo, rel=tol)


@pytest.mark.mpi
@pytest.mark.parametrize("k", [1, 2, 5, 10])
def test_elastica_large_deflection(k):
    m, s = cantilever("nonlocking", 8, k * EI, linear=False)
    r = m.value(0, 1.0)
    v_ref, u_ref = an.elastica_cantilever(k)
    # extensible, shear-deformable beam with h/L = 0.02 vs the inextensible elastica
    assert -r[1] == pytest.approx(v_ref, rel=5e-4)
    assert 1 - r[0] == pytest.approx(u_ref, rel=1e-3)


def test_elastica_reference_values():
    """The shooting solution itself, against Mattiasson's (1981) tabulated elastica."""
    for k, v, u in ((1, 0.30172, 0.05643), (2, 0.49346, 0.16064), (5, 0.71379, 0.38763),
                    (10, 0.81061, 0.55500)):
        ve, ue = an.elastica_cantilever(k)
        assert ve == pytest.approx(v, abs=1e-5)
        assert ue == pytest.approx(u, abs=1e-5)


def test_table3_thickness_locking():
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "tl", Path(__file__).parents[1] / "demos" / "thickness_locking.py")
    tl = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tl)
    _, th_c, _ = tl.rotation_controlled("classical")
    _, th_n, _ = tl.rotation_controlled("nonlocking")
    assert th_c == pytest.approx(an.mid_thickness_classical(0.02, 2.0, 1.0, TABLE1.E, SEC.I),
                                 rel=1e-10)
    assert th_c == pytest.approx(0.01854, abs=5e-6)
    assert th_n == pytest.approx(0.02, rel=1e-3)
    # moment-controlled: the non-locking element bends into the arc theta = ML/(2EI) (to
    # within its cubic interpolation of one element), the classical one locks
    _, _, _, rot_n = tl.moment_controlled("nonlocking")
    _, _, _, rot_c = tl.moment_controlled("classical")
    assert rot_n == pytest.approx(0.375, rel=2e-2)
    assert rot_c < 0.3 * 0.375


def test_poisson_locking_continuum_law():
    """Eq. 10: with the continuum law, bending stiffens by 1/(1 - 2 nu^2/(1 - nu))."""
    nu = 0.3
    mat = Material(E=2e8, nu=nu, rho=7750)
    F = 1e-4
    d = {}
    for law in ("zero", "continuum", "plane_stress", "decoupled"):
        m, _ = cantilever("nonlocking", 4, F, material=mat, poisson=law,
                          section=RectangularSection(0.002, 0.002), L=1.0)
        d[law] = -m.value(0, 1.0)[1]
    euler = an.tip_deflection_euler(F, 1.0, 2e8, RectangularSection(0.002, 0.002).I)
    assert d["zero"] == pytest.approx(euler, rel=1e-4)  # h/L = 2e-3: shear negligible
    assert d["decoupled"] == pytest.approx(euler, rel=1e-4)
    # the continuum law: E22 is constant in y, so it cannot relieve the bending strain and
    # the bending modulus is lambda + 2 mu = E (1-nu)/((1+nu)(1-2nu)): Eq. 10's locking factor
    assert d["continuum"] == pytest.approx(euler * (1 - 2 * nu**2 / (1 - nu)), rel=1e-4)
    # plane stress: lambda* + 2 mu = E/(1 - nu^2), locking reduced, not removed
    assert d["plane_stress"] == pytest.approx(euler * (1 - nu**2), rel=1e-4)


def test_min_increment_failure_reports_load_reached():
    m = BeamModel([Bar((0, 0), (1, 0), 1)], "nonlocking", TABLE1, SEC)
    m.clamp(0, 0.0)
    m.add_force(0, 1.0, (0.0, -1e9))  # k = 4e8: far beyond one element's reach
    s = StaticSolver(m, initial_increment=1.0, min_increment=0.2)
    with pytest.raises(ConvergenceError) as err:
        s.solve()
    assert "load factor" in str(err.value)
    assert 0.0 <= err.value.reached < 1.0
    assert np.all(np.isfinite(m.q.x.array))


@pytest.mark.parametrize("el,nel", [("nonlocking", 8), ("classical", 16)])
def test_distributed_load_cantilever(el, nel):
    """Uniform line load q on the Table 1 cantilever: Timoshenko tip deflection
    q L^4/(8 E I) + q L^2/(2 G A), G = E/2 (nu = 0, no shear factor, as Eq. 40)."""
    qy = -0.5
    m = BeamModel([Bar((0, 0), (1, 0), nel)], el, TABLE1, SEC)
    m.clamp(0, 0.0)
    m.add_line_load(0, (0.0, qy))
    StaticSolver(m, linear=True).solve()
    w = qy / (8 * TABLE1.E * SEC.I) + qy / (2 * (TABLE1.E / 2) * SEC.area)
    assert m.value(0, 1.0)[1] == pytest.approx(w, rel=2e-3 if el == "classical" else 1e-4)
    # a transverse load gives no axial displacement in the linear solution
    assert m.value(0, 1.0)[0] == pytest.approx(1.0, abs=1e-12)


def _tip(model, bar):
    return model.value(bar, 1.0)


@pytest.mark.mpi
@pytest.mark.parametrize("nel", [1, 2, 4])
@pytest.mark.parametrize("linear", [True, False])
def test_per_bar_element_types(nel, linear):
    """A classical bar beside a non-locking bar in one model equals the pure models:
    the classical element is built in the non-locking space by constraints."""
    P = -1.0 if linear else -2.0 * TABLE1.E * SEC.I  # k = PL^2/EI = 2: large deflection
    mixed = BeamModel([Bar((0, 0), (1, 0), nel, element="classical"),
                       Bar((0, 1), (1, 1), nel, element="nonlocking")],
                      "nonlocking", TABLE1, SEC)
    for b in (0, 1):
        mixed.clamp(b, 0.0)
        mixed.add_force(b, 1.0, (0.0, P))
    StaticSolver(mixed, linear=linear).solve()
    pure = {}
    for el in ("classical", "nonlocking"):
        m = BeamModel([Bar((0, 0), (1, 0), nel)], el, TABLE1, SEC)
        m.clamp(0, 0.0)
        m.add_force(0, 1.0, (0.0, P))
        StaticSolver(m, linear=linear).solve()
        pure[el] = m.value(0, 1.0)
    assert np.allclose(_tip(mixed, 0), pure["classical"], rtol=1e-9, atol=1e-12)
    assert np.allclose(_tip(mixed, 1) - [0, 1], pure["nonlocking"], rtol=1e-9, atol=1e-12)
    if linear and nel == 1:
        assert _tip(mixed, 0)[1] == pytest.approx(-0.093775, rel=1e-6)  # Table 2, locked


def test_static_lu_uses_the_plain_triangular_solve():
    """The static solver's LU (one rank) uses PETSc's plain triangular solve too, after the
    refactorisations of a load-stepped nonlinear solve, with the same answer as before:
    the large-deflection cantilever against the elastica (as in
    test_elastica_large_deflection), and the option is not left set."""
    from petsc4py import PETSc

    k = 1.0
    m, s = cantilever("nonlocking", 8, k * EI, linear=False)
    assert sum(s.iterations) >= 3  # as many factorisations
    F = s.snes.getKSP().getPC().getFactorMatrix()
    assert "not using I-node routines" in matrix_info(F)
    assert not PETSc.Options().hasName("mat_no_inode")
    r = m.value(0, 1.0)
    v_ref, u_ref = an.elastica_cantilever(k)
    assert -r[1] == pytest.approx(v_ref, rel=5e-4)
    assert 1 - r[0] == pytest.approx(u_ref, rel=1e-3)
