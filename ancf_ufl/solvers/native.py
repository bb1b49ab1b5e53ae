"""The substructuring LU's solve in C: one call per solve, not a dozen NumPy calls.

Between the heavy C work of a Newton iteration (assembly, the triangular solves), each
small NumPy operation in Python is slow (its code and data are out of the caches): the
NumPy Woodbury solve of :class:`SubstructureLU` makes about ten of them per solve
(docs/performance.md compares the two solves). Here
the whole solve (local triangular solves, U^T y, the one exchange of |Gamma| numbers,
the low-rank correction) is one C function, compiled with cffi on first use against
the PETSc and MPI that petsc4py runs on, and kept in a cache
($XDG_CACHE_HOME/ancf_ufl or ~/.cache/ancf_ufl, keyed by the source and the PETSc
version). Without a C compiler, or with ``ANCF_UFL_NATIVE_SOLVE=0``, the NumPy
version in :mod:`substructure` runs instead (the same numbers, tested).
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
from pathlib import Path

CTX = """
typedef struct {
  /* the solve: LU factors of D, sequential work vectors, U's nonzero rows, buffers */
  uintptr_t F, bseq, yseq; int nur; const int *urows; const double *Ur; int kp; double *t;
  double *tbuf; const int *counts; const int *displs; uintptr_t comm; double *CP;
  int k; const double *W; int nloc; double *w;
  /* the set-up's dense part: U^T W per rank, gathered, scattered into C, inverted */
  double *Kp; double *kbuf; const int *kcounts; const int *kdispls; int nk;
  const int *c_index; const int *mycols; const int *vt_index; double *C;
  long napply;  /* solves made through the shell */
} woodbury_ctx;
"""

CDEF = CTX + """
int woodbury_apply(woodbury_ctx *c, uintptr_t b, uintptr_t x);
int woodbury_setup(woodbury_ctx *c);
int woodbury_install_shell(uintptr_t pc, woodbury_ctx *c);
"""

SOURCE = r"""
#include <math.h>
#include <stdint.h>
#include <mpi.h>
#include <petscksp.h>
""" + CTX + r"""
/* x = D^-1 b - W CP gather(U_r^T (D^-1 b)[urows]) on this rank (see substructure.py):
   F the LU factors of D, bseq/yseq sequential work vectors whose arrays are placed on
   b's and x's; Ur (nur x kp) row-major, CP (kp x k) row-major with the columns already
   in gathered order, W (nloc x kp) column-major. k == 0: the local solve only. */
int woodbury_apply(woodbury_ctx *c, uintptr_t bh, uintptr_t xh)
{
  Mat F = (Mat)c->F;
  Vec b = (Vec)bh, x = (Vec)xh, bseq = (Vec)c->bseq, yseq = (Vec)c->yseq;
  const PetscScalar *ba;
  PetscScalar *xa;
  PetscErrorCode ierr;
  const int kp = c->kp, k = c->k, nloc = c->nloc;
  ierr = VecGetArrayRead(b, &ba); if (ierr) return (int)ierr;
  ierr = VecGetArray(x, &xa); if (ierr) return (int)ierr;
  ierr = VecPlaceArray(bseq, ba); if (ierr) return (int)ierr;
  ierr = VecPlaceArray(yseq, xa); if (ierr) return (int)ierr;
  ierr = MatSolve(F, bseq, yseq); if (ierr) return (int)ierr;
  ierr = VecResetArray(yseq); if (ierr) return (int)ierr;
  ierr = VecResetArray(bseq); if (ierr) return (int)ierr;
  ierr = VecRestoreArrayRead(b, &ba); if (ierr) return (int)ierr;
  if (k > 0) {
    for (int j = 0; j < kp; j++) c->t[j] = 0.0;
    for (int i = 0; i < c->nur; i++) {
      const double yi = xa[c->urows[i]];
      for (int j = 0; j < kp; j++) c->t[j] += c->Ur[i * kp + j] * yi;
    }
    int err = MPI_Allgatherv(c->t, kp, MPI_DOUBLE, c->tbuf, c->counts, c->displs, MPI_DOUBLE,
                             (MPI_Comm)c->comm);
    if (err != MPI_SUCCESS) return 1000 + err;
    for (int j = 0; j < kp; j++) {
      double s = 0.0;
      for (int l = 0; l < k; l++) s += c->CP[j * k + l] * c->tbuf[l];
      c->w[j] = s;
    }
    for (int j = 0; j < kp; j++) {
      const double *Wj = c->W + (size_t)j * nloc;
      const double wj = c->w[j];
      for (int i = 0; i < nloc; i++) xa[i] -= Wj[i] * wj;
    }
  }
  ierr = VecRestoreArray(x, &xa);  /* x's state increases: no stale cached norm */
  return (int)ierr;
}

/* The same solve as the apply of a PCSHELL: PETSc calls it with no Python in between
   (the set-up is the owner's, with each new matrix; the context holds the arguments). */
static PetscErrorCode woodbury_shell_apply(PC pc, Vec b, Vec x)
{
  woodbury_ctx *c;
  PetscCall(PCShellGetContext(pc, &c));
  c->napply++;
  int err = woodbury_apply(c, (uintptr_t)b, (uintptr_t)x);
  PetscCheck(err == 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "substructuring LU solve: error %d", err);
  return PETSC_SUCCESS;
}

int woodbury_install_shell(uintptr_t pch, woodbury_ctx *c)
{
  PC pc = (PC)pch;
  PetscErrorCode ierr;
  ierr = PCSetType(pc, PCSHELL); if (ierr) return (int)ierr;
  ierr = PCShellSetContext(pc, c); if (ierr) return (int)ierr;
  ierr = PCShellSetApply(pc, woodbury_shell_apply); if (ierr) return (int)ierr;
  ierr = PCShellSetName(pc, "substructuring LU (Woodbury), solve in C"); if (ierr) return (int)ierr;
  return 0;
}

/* After W = D^-1 U: Kp = U_r^T W[urows] (kp x kp, row-major), gathered from all ranks
   into kbuf (nk numbers); C = I + kbuf scattered to c_index (k x k, row-major, in the
   scratch C of k x 2k), its inverse by Gauss-Jordan with partial pivoting, and
   CP[j, vt_index[l]] = C^-1[mycols[j], l]. Returns 1 if C is singular. */
int woodbury_setup(woodbury_ctx *c)
{
  const int kp = c->kp, k = c->k, nloc = c->nloc;
  for (int a = 0; a < kp; a++)
    for (int b = 0; b < kp; b++) {
      double s = 0.0;
      for (int i = 0; i < c->nur; i++)
        s += c->Ur[i * kp + a] * c->W[(size_t)b * nloc + c->urows[i]];
      c->Kp[a * kp + b] = s;
    }
  int err = MPI_Allgatherv(c->Kp, kp * kp, MPI_DOUBLE, c->kbuf, c->kcounts, c->kdispls,
                           MPI_DOUBLE, (MPI_Comm)c->comm);
  if (err != MPI_SUCCESS) return 1000 + err;
  /* [C | I] -> [I | C^-1], in place: A (k x 2k) */
  double *A = c->C;
  for (int i = 0; i < k; i++)
    for (int j = 0; j < 2 * k; j++) A[i * 2 * k + j] = (j == i || j == i + k) ? 1.0 : 0.0;
  for (int m = 0; m < c->nk; m++) {
    const int r = c->c_index[m] / k, col = c->c_index[m] % k;
    A[r * 2 * k + col] += c->kbuf[m];
  }
  for (int col = 0; col < k; col++) {
    int piv = col;
    for (int r = col + 1; r < k; r++)
      if (fabs(A[r * 2 * k + col]) > fabs(A[piv * 2 * k + col])) piv = r;
    if (A[piv * 2 * k + col] == 0.0) return 1;
    if (piv != col)
      for (int j = 0; j < 2 * k; j++) {
        const double tmp = A[col * 2 * k + j];
        A[col * 2 * k + j] = A[piv * 2 * k + j];
        A[piv * 2 * k + j] = tmp;
      }
    const double d = 1.0 / A[col * 2 * k + col];
    for (int j = 0; j < 2 * k; j++) A[col * 2 * k + j] *= d;
    for (int r = 0; r < k; r++) {
      if (r == col) continue;
      const double f = A[r * 2 * k + col];
      if (f == 0.0) continue;
      for (int j = 0; j < 2 * k; j++) A[r * 2 * k + j] -= f * A[col * 2 * k + j];
    }
  }
  for (int j = 0; j < kp; j++)
    for (int l = 0; l < k; l++) c->CP[j * k + c->vt_index[l]] = A[c->mycols[j] * 2 * k + k + l];
  return 0;
}
"""


FLAGS = ["-O3"]  # no -march=native: a cache directory may be shared by machines


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "ancf_ufl"


def _build(name: str, where: Path):
    """Compile the module (mpicc: the compiler PETSc was built with) into ``where``."""
    import cffi
    import petsc4py

    petsc_dir = Path(petsc4py.get_config()["PETSC_DIR"])
    arch = petsc4py.get_config().get("PETSC_ARCH") or ""
    inc = [str(petsc_dir / "include"), str(petsc_dir / arch / "include")]
    lib = [str(petsc_dir / "lib"), str(petsc_dir / arch / "lib")]
    libs = [p.name[3:-3] for d in lib if Path(d).is_dir() for p in Path(d).glob("libpetsc*.so")]
    ffi = cffi.FFI()
    ffi.cdef(CDEF)
    ffi.set_source(name, SOURCE, include_dirs=inc, library_dirs=lib,
                   runtime_library_dirs=lib, libraries=sorted(set(libs))[:1] or ["petsc"],
                   extra_compile_args=FLAGS)
    env = {k: os.environ.get(k) for k in ("CC", "LDSHARED")}
    os.environ["CC"] = env["CC"] or "mpicc"
    os.environ["LDSHARED"] = env["LDSHARED"] or f"{os.environ['CC']} -shared"
    try:
        tmp = where / f"build-{os.getpid()}"
        out = ffi.compile(tmpdir=str(tmp), verbose=False)
        target = where / Path(out).name
        os.replace(out, target)  # atomic: another process never sees half a file
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        for k, v in env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return target


_LIB = None


def load(comm=None):
    """The compiled module as ``(ffi, lib)`` (built on first use, by rank 0 of ``comm``
    while the others wait; cached under a key of the source, the flags and the PETSc
    version), or None if it cannot be had (the NumPy path is then used). Decided once
    per process."""
    global _LIB
    if _LIB is not None:
        return _LIB or None
    if os.environ.get("ANCF_UFL_NATIVE_SOLVE", "1") == "0":
        _LIB = False
        return None
    from petsc4py import PETSc

    key = hashlib.sha1((SOURCE + CDEF + str(FLAGS) + str(PETSc.Sys.getVersion()))
                       .encode()).hexdigest()[:12]
    name = f"_ancf_woodbury_{key}"
    where = _cache_dir()
    target = where / (name + importlib.machinery.EXTENSION_SUFFIXES[0])
    ok = True
    if (comm is None or comm.rank == 0) and not target.exists():
        try:
            where.mkdir(parents=True, exist_ok=True)
            _build(name, where)
        except Exception:  # no compiler, no headers: the NumPy path
            ok = False
    if comm is not None and comm.size > 1:
        ok = comm.bcast(ok, root=0)  # the others wait for the build
    _LIB = False
    if ok and target.exists():  # (a rank without the cache directory: the NumPy path,
        try:  # which makes the same exchanges)
            spec = importlib.util.spec_from_file_location(name, target)
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            _LIB = (mod.ffi, mod.lib)
        except ImportError:
            pass
    return _LIB or None


def status(comm=None) -> tuple[bool, str]:
    """Whether the solve runs in C, and why (for ``ancf-ufl info``): ``(True, the compiled
    module's path)`` when :func:`load` gives the module, else ``(False, the reason)``.

    Calls :func:`load` (collective over ``comm``; it builds the cache when missing, the only
    side effect). When that found no module, the build (or the import) is tried once more,
    on rank 0, only to tell the compiler's (or the loader's) error."""
    lib = load(comm)
    from petsc4py import PETSc

    key = hashlib.sha1((SOURCE + CDEF + str(FLAGS) + str(PETSc.Sys.getVersion()))
                       .encode()).hexdigest()[:12]  # (as load's)
    name = f"_ancf_woodbury_{key}"
    where = _cache_dir()
    target = where / (name + importlib.machinery.EXTENSION_SUFFIXES[0])
    if lib is not None:
        return True, str(target)
    if os.environ.get("ANCF_UFL_NATIVE_SOLVE", "1") == "0":
        return False, "switched off by ANCF_UFL_NATIVE_SOLVE=0"
    if comm is not None and comm.rank != 0:
        return False, "see rank 0"

    def last_line(err):
        lines = [s.strip() for s in str(err).splitlines() if s.strip()]
        text = lines[-1] if lines else ""
        return f"{type(err).__name__}: {text}"[:200]

    if not target.exists():
        try:
            where.mkdir(parents=True, exist_ok=True)
            _build(name, where)
        except Exception as err:  # noqa: BLE001 (the reason is all we want)
            return False, f"build failed in {where} ({last_line(err)})"
        return False, "the build failed at first and worked on a second try (used next time)"
    try:
        spec = importlib.util.spec_from_file_location(name, target)
        spec.loader.exec_module(importlib.util.module_from_spec(spec))
    except ImportError as err:
        return False, f"{target} does not load ({last_line(err)})"
    return False, f"{target} loads only now (used next time)"
