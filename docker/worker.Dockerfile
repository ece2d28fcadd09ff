# A printprep worker: takes job ids from Redis, runs each repair in a child process with a
# wall-clock and memory limit, reads and writes blobs on the shared volume. Scale with
# `docker compose up --scale worker=N`. Build context: the repository root.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
WORKDIR /srv/printprep
COPY pyproject.toml README.md ./
COPY app ./app
COPY worker ./worker
RUN pip install . && useradd --system --uid 10001 printprep && mkdir -p /data && chown printprep /data
USER printprep

ENV PRINTPREP_DATA_DIR=/data
# SIGTERM hands running jobs back to the queue before the worker exits.
STOPSIGNAL SIGTERM
CMD ["printprep", "worker"]
