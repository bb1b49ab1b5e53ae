"""Check that the FEniCSx stack this package is written for is present."""

REQUIRED = {
    "dolfinx": "0.11",
    "dolfinx_mpc": "0.11",
    "basix": "0.11",
    "ufl": "2026.1",
}

_HINT = (
    "ancf_ufl needs the FEniCSx 0.11 stack (dolfinx 0.11, dolfinx_mpc 0.11, basix 0.11, "
    "ufl 2026.1, petsc4py 3.25). Run inside the project's root with 'scripts/inenv python3 ...' "
    "(build it with 'make env'), use docker/Dockerfile, or install Debian unstable's "
    "python3-dolfinx-real and python3-dolfinx-mpc."
)


def check_stack() -> None:
    """Raise ImportError with a clear message when dolfinx is missing or not 0.11."""
    try:
        import dolfinx
    except ImportError as err:  # pragma: no cover - exercised outside the root
        raise ImportError(f"dolfinx is not installed. {_HINT}") from err
    version = dolfinx.__version__
    if not version.startswith(REQUIRED["dolfinx"] + "."):
        raise ImportError(f"dolfinx {version} found, but 0.11.x is required. {_HINT}")
