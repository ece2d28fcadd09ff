# The printprep API: streams uploads to the shared blob volume, writes job records to
# PostgreSQL, enqueues job ids on Redis. Build context: the repository root.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
WORKDIR /srv/printprep
COPY pyproject.toml README.md ./
COPY app ./app
COPY worker ./worker
RUN pip install . && useradd --system --uid 10001 printprep && mkdir -p /data && chown printprep /data
USER printprep

ENV PRINTPREP_DATA_DIR=/data PRINTPREP_HOST=0.0.0.0 PRINTPREP_PORT=8000
EXPOSE 8000
HEALTHCHECK --interval=10s --timeout=3s --retries=3 \
  CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz', timeout=2)"
CMD ["printprep", "api"]
