# printprep images, one file: `--target api` and `--target worker`. Everything is installed from
# requirements/runtime.lock with its hashes checked; nothing is resolved at build time.
# Build context: the repository root (see ../.dockerignore).

# --- build: a virtualenv with the locked dependencies and printprep, built from wheels -------------
FROM python:3.11-slim-bookworm AS build
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /src
COPY requirements/runtime.lock requirements/runtime.lock
RUN python -m venv /opt/printprep \
 && pip download --require-hashes --only-binary=:all: --no-deps -r requirements/runtime.lock -d /wheels \
 && /opt/printprep/bin/pip install --no-index --find-links /wheels --require-hashes --no-deps \
        -r requirements/runtime.lock
# a C compiler in this stage only: the wheel carries the compiled kernels (setup.py), the runtime no compiler
RUN apt-get update && apt-get install -y --no-install-recommends gcc libc6-dev && rm -rf /var/lib/apt/lists/*
COPY pyproject.toml setup.py README.md ./
COPY app ./app
COPY worker ./worker
RUN /opt/printprep/bin/pip wheel --no-deps --no-build-isolation --wheel-dir /wheels/own . \
 && /opt/printprep/bin/pip install --no-index --no-deps /wheels/own/printprep-*.whl

# --- base: the slim runtime both services share ----------------------------------------------------
FROM python:3.11-slim-bookworm AS base
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PATH=/opt/printprep/bin:$PATH \
    PRINTPREP_DATA_DIR=/data
COPY --from=build /opt/printprep /opt/printprep
RUN useradd --system --uid 10001 --home-dir /nonexistent --shell /usr/sbin/nologin printprep \
 && mkdir -p /data && chown printprep /data
WORKDIR /data
USER printprep

# --- api: HTTP on 8000 -----------------------------------------------------------------------------
FROM base AS api
ENV PRINTPREP_HOST=0.0.0.0 PRINTPREP_PORT=8000
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --retries=3 \
  CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2)"]
CMD ["printprep", "api"]

# --- worker: takes job ids from the queue; `docker compose up --scale worker=N` --------------------
FROM base AS worker
# The worker has no port: its check opens the job store, the queue and the blob dir it runs on.
HEALTHCHECK --interval=15s --timeout=10s --retries=3 CMD ["printprep", "check"]
# SIGTERM hands running jobs back to the queue before the worker exits.
STOPSIGNAL SIGTERM
CMD ["printprep", "worker"]
