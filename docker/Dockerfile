# roughgas server image: the C kernel, the service (API + workers) and the client CLI.
#
#   docker build -f docker/Dockerfile -t roughgas .        (the build context is the repo root;
#                                                           `make docker` runs exactly this)
#   docker run -p 8000:8000 -v roughgas-data:/data roughgas
#
# The build stage runs the same steps as the Makefile: `make kernel` (build/libroughgas.a, with
# the GSL headers from libgsl-dev), the Python requirements of requirements.txt, then
# `pip install --no-build-isolation --no-deps ./service ./client` (the service links
# build/libroughgas.a into its cffi extension).  tests/client/test_install.py checks these lines stay in step with the Makefile.
# The runtime stage has the GSL runtime library only, no compiler and no headers.

ARG PYTHON_VERSION=3.11

# ----------------------------------------------------------------------------- build
FROM python:${PYTHON_VERSION}-bookworm AS build

RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      build-essential libgsl-dev \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /src
COPY Makefile requirements.txt ./
COPY kernel/ kernel/
COPY service/ service/
COPY client/ client/

# The Makefile builds with -march=native for the machine it runs on; an image runs elsewhere,
# so the optimisation flags are portable here (override with --build-arg KERNEL_OPT=...).
ARG KERNEL_OPT="-O2 -fno-math-errno"
RUN make kernel OPT="${KERNEL_OPT}"

RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1
# as the Makefile's venv: requirements.txt, then the project's packages without their
# dependencies (the image holds exactly the package set that `make test` tests); not editable,
# since the runtime stage has no source tree
RUN python -m pip install -q --upgrade pip \
 && python -m pip install -q -r requirements.txt \
 && ROUGHGAS_KERNEL_DIR=/src/build \
    python -m pip install -q --no-build-isolation --no-deps ./service ./client \
 && python -c "import roughgas_service.binding as b, roughgas; print('kernel', b.kernel_version(), 'client', roughgas.__version__)" \
 && roughgas --help >/dev/null && roughgas-server --help >/dev/null

# ----------------------------------------------------------------------------- runtime
FROM python:${PYTHON_VERSION}-slim-bookworm AS runtime

RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends libgsl27 \
 && rm -rf /var/lib/apt/lists/*

RUN groupadd --system --gid 10001 roughgas \
 && useradd --system --uid 10001 --gid roughgas --home-dir /data --shell /usr/sbin/nologin \
      roughgas \
 && mkdir -p /data && chown roughgas:roughgas /data

COPY --from=build /opt/venv /opt/venv

ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    ROUGHGAS_DB=/data/roughgas.db \
    ROUGHGAS_HOST=0.0.0.0 \
    ROUGHGAS_PORT=8000 \
    MPLCONFIGDIR=/tmp/matplotlib

USER roughgas
WORKDIR /data
VOLUME ["/data"]
EXPOSE 8000

HEALTHCHECK --interval=30s --timeout=5s --start-period=20s --retries=3 \
  CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:%s/health' % os.environ.get('ROUGHGAS_PORT', '8000'), timeout=4)"]

# the API and ROUGHGAS_WORKERS worker processes (default: one per core)
CMD ["roughgas-server"]
