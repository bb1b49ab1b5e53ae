# ancf_ufl on the FEniCS project's own image of DOLFINx 0.11.0.
#
#   docker build -f docker/Dockerfile -t ancf-ufl .
#   docker run --rm -it ancf-ufl ancf-ufl info
#   docker run --rm -it -v "$PWD":/work -w /work ancf-ufl make test
#
# NOT BUILT IN CI: there is no Docker on the machines this project is tested on, so this
# file has never been built there. Its steps follow the upstream Dockerfiles
# (FEniCS/dolfinx docker/Dockerfile.end-user and .test-env; jorgensd/dolfinx_mpc
# docker/Dockerfile); report what breaks. The project's tested environment is
# scripts/env + scripts/inenv (Debian unstable, scripts/packages.txt).
#
# The base is a release tag, not a moving one (:stable, :nightly). A tag can still be
# pushed again; pin its digest for a bit-for-bit rebuild:
#   FROM dolfinx/dolfinx:v0.11.0@sha256:<digest of `docker pull dolfinx/dolfinx:v0.11.0`>
# What the image brings (upstream's recipe): DOLFINx, Basix, UFL and FFCx 0.11 (DOLFINx
# real mode on the Python path by default), PETSc and SLEPc 3.25 with petsc4py/slepc4py
# (MUMPS, SuperLU, SuperLU_dist, SuiteSparse, hypre), mpi4py and OpenMPI, gmsh built from
# source (its Python API in /usr/local/lib, without pip metadata), numpy, scipy, cffi,
# matplotlib, pytest, compilers and cmake. It has no dolfinx_mpc: that is built below
# from its v0.11.0 tag (the C++ library with cmake, then its Python module against it),
# as dolfinx_mpc's own Dockerfile does; a pip install of dolfinx_mpc alone would not
# find the C++ library.
FROM dolfinx/dolfinx:v0.11.0

ARG DOLFINX_MPC_VERSION=v0.11.0
WORKDIR /tmp
RUN git clone --depth 1 -b ${DOLFINX_MPC_VERSION} https://github.com/jorgensd/dolfinx_mpc.git \
 && . /usr/local/bin/dolfinx-real-mode \
 && cmake -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_INSTALL_PREFIX=/usr/local/dolfinx-real \
      -B build-mpc -S dolfinx_mpc/cpp \
 && cmake --build build-mpc && cmake --install build-mpc \
 && site=$(python3 -c "import dolfinx, os; print(os.path.dirname(os.path.dirname(dolfinx.__file__)))") \
 && python3 -m pip install --break-system-packages --no-build-isolation --no-deps --no-cache-dir \
      --target "$site" ./dolfinx_mpc/python \
 && rm -rf /tmp/dolfinx_mpc /tmp/build-mpc

# ancf_ufl itself. --no-deps: the stack is already here, and pip could not see gmsh
# (installed without pip metadata) and would fetch a second copy from PyPI.
COPY . /opt/ancf_ufl
RUN python3 -m pip install --break-system-packages --no-build-isolation --no-deps \
      --no-cache-dir /opt/ancf_ufl

# one container, one machine: shared-memory MPI, without UCX's memory hooks (as
# scripts/inenv: MPI loads in 0.2 s instead of 1.7 s)
ENV OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
    OMPI_MCA_rmaps_base_oversubscribe=1 MPLBACKEND=Agg \
    OMPI_MCA_btl=self,sm OMPI_MCA_pml=ob1 UCX_MEM_EVENTS=no \
    ANCF_UFL_NATIVE=1
# the stack loads and the C solve builds (into /root/.cache/ancf_ufl)
RUN cd / && ancf-ufl info
WORKDIR /work
# Inside the image the stack is native: run without scripts/inenv, e.g.
#   ancf-ufl run /opt/ancf_ufl/demos/scenes/table2_cantilever.toml -o /tmp/t2
#   (with the checkout mounted at /work) python3 demos/cantilever.py ; python3 -m pytest -q
