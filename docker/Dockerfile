# The same environment as scripts/env, for users with Docker:
#   docker build -f docker/Dockerfile -t ancf-ufl .
#   docker run --rm -it -v "$PWD":/work -w /work ancf-ufl make test
# The package list is scripts/packages.txt (shared with scripts/env and the README).
FROM debian:unstable
COPY scripts/packages.txt /tmp/packages.txt
RUN apt-get -o Acquire::Check-Valid-Until=false update \
 && DEBIAN_FRONTEND=noninteractive apt-get -o Acquire::Check-Valid-Until=false install -y \
      --no-install-recommends $(grep -v '^\s*#' /tmp/packages.txt) \
 && apt-get clean && rm -rf /var/lib/apt/lists/*
# one container, one machine: shared-memory MPI, without UCX's memory hooks (as
# scripts/inenv: MPI loads in 0.2 s instead of 1.7 s)
ENV OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
    OMPI_MCA_rmaps_base_oversubscribe=1 MPLBACKEND=Agg \
    OMPI_MCA_btl=self,sm OMPI_MCA_pml=ob1 UCX_MEM_EVENTS=no \
    ANCF_UFL_NATIVE=1
# Inside the image the stack is native: run without scripts/inenv, e.g.
#   python3 demos/cantilever.py ; python3 -m pytest -q
