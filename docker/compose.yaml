# printprep scaled out: the API, N workers, Redis (queue) and PostgreSQL (job records);
# blobs (uploads, results, reports) on a volume shared by the API and every worker.
# Secure by default: the `secrets` service writes the API key and the Redis and PostgreSQL
# passwords into the `secrets` volume on first start (never committed, kept across restarts);
# only the API is published, on loopback; Redis and PostgreSQL publish no port.
#
#   docker compose -f docker/compose.yaml up --build --scale worker=4
#   KEY=$(docker compose -f docker/compose.yaml run --rm secrets cat /secrets/api_key)
#   curl --data-binary @part.stl -H 'Content-Type: model/stl' -H "X-API-Key: $KEY" localhost:8000/v1/jobs
name: printprep

x-printprep-env: &printprep-env
  PRINTPREP_DATA_DIR: /data
  PRINTPREP_QUEUE_NAME: printprep

# The secrets become the environment of the command: the passwords never appear in this file.
x-with-secrets: &with-secrets
  - /bin/sh
  - -c
  - >-
    export PRINTPREP_API_KEYS="$$(cat /secrets/api_key)"
    PRINTPREP_QUEUE_URL="redis://:$$(cat /secrets/redis_password)@redis:6379/0"
    PRINTPREP_DATABASE_URL="postgresql://printprep:$$(cat /secrets/postgres_password)@postgres:5432/printprep"
    && exec "$$@"
  - --

services:
  secrets:
    image: busybox:1.36
    command:
      - /bin/sh
      - -c
      - >-
        umask 077 && for name in api_key redis_password postgres_password; do
        [ -s /secrets/$$name ] || head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n' > /secrets/$$name;
        done && chmod 0444 /secrets/*
    volumes:
      - secrets:/secrets
    restart: "no"

  api:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: api
    entrypoint: *with-secrets
    command: ["printprep", "api"]
    environment:
      <<: *printprep-env
      PRINTPREP_HOST: 0.0.0.0
      PRINTPREP_PORT: "8000"
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - blobs:/data
      - secrets:/secrets:ro
    depends_on:
      secrets:
        condition: service_completed_successfully
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    restart: unless-stopped

  worker:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: worker
    entrypoint: *with-secrets
    command: ["printprep", "worker"]
    environment:
      <<: *printprep-env
      PRINTPREP_WORKERS: "1"
    volumes:
      - blobs:/data
      - secrets:/secrets:ro
    depends_on:
      secrets:
        condition: service_completed_successfully
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    healthcheck:  # `printprep check` needs the passwords the entrypoint exports
      test:
        - CMD-SHELL
        - >-
          PRINTPREP_QUEUE_URL="redis://:$$(cat /secrets/redis_password)@redis:6379/0"
          PRINTPREP_DATABASE_URL="postgresql://printprep:$$(cat /secrets/postgres_password)@postgres:5432/printprep"
          printprep check
      interval: 30s
      timeout: 10s
    deploy:
      replicas: 2
    stop_grace_period: 30s
    restart: unless-stopped

  redis:
    image: redis:7-alpine
    command: ["/bin/sh", "-c", "exec redis-server --appendonly yes --requirepass \"$$(cat /secrets/redis_password)\""]
    volumes:
      - redis-data:/data
      - secrets:/secrets:ro
    depends_on:
      secrets:
        condition: service_completed_successfully
    healthcheck:
      test: ["CMD-SHELL", "REDISCLI_AUTH=\"$$(cat /secrets/redis_password)\" redis-cli ping | grep -q PONG"]
      interval: 5s
      timeout: 3s
      retries: 10

  postgres:
    image: postgres:16-alpine
    environment:
      POSTGRES_USER: printprep
      POSTGRES_PASSWORD_FILE: /secrets/postgres_password
      POSTGRES_DB: printprep
    volumes:
      - postgres-data:/var/lib/postgresql/data
      - secrets:/secrets:ro
    depends_on:
      secrets:
        condition: service_completed_successfully
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U printprep -d printprep"]
      interval: 5s
      timeout: 3s
      retries: 10

volumes:
  secrets:
  blobs:
  redis-data:
  postgres-data:
