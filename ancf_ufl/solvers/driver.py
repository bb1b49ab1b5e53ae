"""The set-up of a dynamic run: problem, integrator and initial state in one call."""

from __future__ import annotations

from .dynamic import GeneralizedAlpha
from .problem import BeamProblem


def dynamic_run(model, dt: float, rho_inf: float | None = None, *, start=None, v0=None,
                load=None) -> GeneralizedAlpha:
    """The generalized-alpha integrator of a model, at its initial state.

    Step it with :meth:`GeneralizedAlpha.run` or :func:`~ancf_ufl.solvers.march.march`;
    its problem (a :class:`BeamProblem`) is ``integrator.p``.

    Parameters
    ----------
    model : ancf_ufl.model.BeamModel
        Compiled here if it is not.
    dt : float
        The time step, s.
    rho_inf : float, optional
        Spectral radius at infinity (default: :func:`~ancf_ufl.solvers.time_setting`).
    start : dolfinx.fem.Function, optional
        The initial configuration, a Function on V (default the model's current ``q``;
        ``model.q0`` starts from the reference configuration).
    v0 : dolfinx.fem.Function, optional
        The initial velocity, a Function on V (default zero; prescribed motions then
        start with their own velocity).
    load : callable, optional
        ``load(t)``, the load factor of the point forces, line loads and moments.

    Returns
    -------
    GeneralizedAlpha
        At t = 0 with q, v and the consistent initial acceleration.
    """
    problem = BeamProblem(model, load)
    ga = GeneralizedAlpha(problem, dt=dt, rho_inf=rho_inf)
    system = problem.system
    q0 = system.create_vector()
    system.reduce(model.space.q if start is None else start, q0)
    v = None
    if v0 is not None:
        v = system.create_vector()
        system.reduce(v0, v)
    ga.set_initial_state(q0, v)
    q0.destroy()
    if v is not None:
        v.destroy()
    return ga
