"""Thermal strain (ancf_ufl.thermal): free expansion, clamped bar force, gradient bending."""

import math

import dolfinx.fem.petsc as fem_petsc
import numpy as np
import pytest
from petsc4py import PETSc

from ancf_ufl import TABLE1, Bar, BeamModel, RectangularSection, StaticSolver

SEC = RectangularSection(0.02, 0.02)
ALPHA = 1.2e-5


def bar(el, nel):
    return BeamModel([Bar((0, 0), (1, 0), nel)], el, TABLE1, SEC)


@pytest.mark.mpi
@pytest.mark.parametrize("el", ["nonlocking", "classical"])
def test_free_expansion(el):
    """Uniform dT on a bar clamped at one end only: tip at L (1 + alpha dT), no stress."""
    dT = 80.0
    m = bar(el, 2)
    m.clamp(0, 0.0)
    m.add_thermal_strain(ALPHA, mean=dT)
    StaticSolver(m).solve()
    assert m.value(0, 1.0)[0] == pytest.approx(1 + ALPHA * dT, rel=1e-12)
    assert m.value(0, 1.0)[1] == pytest.approx(0.0, abs=1e-12)
    assert m.strain_energy() < 1e-20


@pytest.mark.parametrize("el", ["nonlocking", "classical"])
def test_clamped_bar_axial_force(el):
    """Both ends clamped: axial force N = -E A E_th, E_th = alpha dT (1 + alpha dT / 2)."""
    dT = 80.0
    m = bar(el, 2)
    m.clamp(0, 0.0)
    m.clamp(0, 1.0)
    m.add_thermal_strain(ALPHA, mean=dT)
    StaticSolver(m).solve()
    f = fem_petsc.assemble_vector(m.residual)  # internal forces, no supports
    f.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    d = m._owned(m.dofs(0, 1.0, "r"))
    N = m.comm.allreduce(float(f.array_r[d[0]]) if len(d) else 0.0)
    e = ALPHA * dT
    assert N == pytest.approx(-TABLE1.E * SEC.area * (e + e * e / 2), rel=1e-9)
    assert N == pytest.approx(-TABLE1.E * SEC.area * ALPHA * dT, rel=1e-3)
    f.destroy()


# classical: 1.7e-5 off and 7e-6 of the bending energy scale left as spurious strain
# energy (measured): its linear r_y cannot keep unit length round a curve (thickness locking)
@pytest.mark.parametrize("el,nel,tol,etol", [("nonlocking", 8, 1e-5, 1e-12),
                                             ("classical", 8, 5e-5, 5e-5)])
def test_gradient_bends_to_a_circle(el, nel, tol, etol):
    """dT = g y: the cantilever bends to a circle of curvature kappa = alpha g (hot side
    longer, so it curls towards -y); tip at (sin(kL)/k, -(1 - cos(kL))/k)."""
    g = 2000.0  # K/m: 40 K across the 20 mm section
    m = bar(el, nel)
    m.clamp(0, 0.0)
    m.add_thermal_strain(ALPHA, gradient=g)
    StaticSolver(m).solve()
    k = ALPHA * g
    tip = m.value(0, 1.0)
    assert tip[1] == pytest.approx(-(1 - math.cos(k)) / k, rel=tol)
    assert tip[0] == pytest.approx(math.sin(k) / k, rel=tol / 1000)
    scale = 0.5 * TABLE1.E * SEC.I * k * k  # bending energy of that curvature, 1 m
    assert m.strain_energy() < etol * scale  # the thermal bending is stress free


def test_time_dependent_gradient_in_dynamics():
    """A callable gradient is evaluated at the stage time: a slow ramp gives the static
    curvature at its end (quasi-static), for the non-locking element."""
    from ancf_ufl.solvers import BeamProblem, GeneralizedAlpha

    g, T = 2000.0, 20.0  # ramp time >> first period (1.9 s)
    m = bar("nonlocking", 4)
    m.clamp(0, 0.0)
    m.add_thermal_strain(ALPHA, gradient=lambda t: g * min(t / T, 1.0))
    ga = GeneralizedAlpha(BeamProblem(m), dt=0.02, rho_inf=0.5)
    q0 = m.create_vector()
    m.get_state(q0)
    ga.set_initial_state(q0)
    ga.run(T)
    k = ALPHA * g
    assert m.value(0, 1.0, "r", ga.q)[1] == pytest.approx(-(1 - math.cos(k)) / k, rel=2e-2)


def test_bad_alpha():
    from ancf_ufl import ModelError

    m = bar("nonlocking", 1)
    with pytest.raises(ModelError, match="alpha"):
        m.add_thermal_strain(-1.0, mean=1.0)
    with pytest.raises(ModelError, match="finite"):
        m.add_thermal_strain(1e-5, mean=float("nan"))
    assert np.isfinite(ALPHA)


def test_temperature_as_function_and_ufl_expression():
    """dT from a dolfinx Function (e.g. a heat solve) and from a UFL expression of s:
    a linear dT = c s expands the bar by alpha c L^2 / 2 (the stretch is exact)."""
    import dolfinx.fem as fem
    import ufl

    c = 100.0  # K/m
    for kind in ("function", "ufl"):
        m = bar("nonlocking", 4)
        m.clamp(0, 0.0)
        x = ufl.SpatialCoordinate(m.mesh)
        if kind == "function":
            T = fem.Function(fem.functionspace(m.mesh, ("Lagrange", 1)))
            T.interpolate(lambda p: c * p[0])  # exact in P1
            th = m.add_thermal_strain(ALPHA, mean=T)
        else:
            th = m.add_thermal_strain(ALPHA, mean=c * x[0])
        StaticSolver(m).solve()
        assert m.value(0, 1.0)[0] == pytest.approx(1 + ALPHA * c / 2, rel=1e-12)
        assert m.strain_energy() < 1e-18
        assert th.fields["mean"] is not None


@pytest.mark.parametrize("el", ["nonlocking", "classical"])
def test_free_expansion_with_the_section(el):
    """transverse=True: the section expands too. A bar pinned at one end and on a roller at
    the other (no support holds r_y) under a uniform dT: length L (1 + alpha dT), section
    thickness h (1 + alpha dT) at every node that carries r_y, zero strain energy."""
    dT = 80.0
    m = bar(el, 2)
    m.pin(0, 0.0)
    m.slider(0, 1.0, "x")
    m.add_thermal_strain(ALPHA, mean=dT, transverse=True)
    StaticSolver(m).solve()
    grow = 1 + ALPHA * dT
    assert m.value(0, 1.0)[0] == pytest.approx(grow, rel=1e-12)
    fractions = (0.0, 0.25, 0.5, 0.75, 1.0) if el == "nonlocking" else (0.0, 0.5, 1.0)
    for f in fractions:
        assert m.thickness(0, f) == pytest.approx(SEC.h * grow, rel=1e-12), f
        assert m.value(0, f, "r_y")[0] == pytest.approx(0.0, abs=1e-12)
    assert m.strain_energy() < 1e-20
    # the axial-only strain leaves the section at h: the transverse part is what moved it
    m2 = bar(el, 2)
    m2.pin(0, 0.0)
    m2.slider(0, 1.0, "x")
    m2.add_thermal_strain(ALPHA, mean=dT)
    StaticSolver(m2).solve()
    assert m2.thickness(0, 0.5) == pytest.approx(SEC.h, rel=1e-9)
