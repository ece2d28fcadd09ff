# printprep scaled out: the API, N workers, Redis (queue) and PostgreSQL (job records);
# blobs (uploads, results, reports) on a volume shared by the API and every worker.
#
#   docker compose -f docker/compose.yaml up --build --scale worker=4
#   curl --data-binary @part.stl -H 'Content-Type: model/stl' localhost:8000/v1/jobs
name: printprep

x-printprep-env: &printprep-env
  PRINTPREP_DATA_DIR: /data
  PRINTPREP_DATABASE_URL: postgresql://printprep:printprep@postgres:5432/printprep
  PRINTPREP_QUEUE_URL: redis://redis:6379/0
  PRINTPREP_QUEUE_NAME: printprep

services:
  api:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: api
    environment:
      <<: *printprep-env
      PRINTPREP_HOST: 0.0.0.0
      PRINTPREP_PORT: "8000"
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - blobs:/data
    depends_on:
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
    environment:
      <<: *printprep-env
      PRINTPREP_WORKERS: "1"
    volumes:
      - blobs:/data
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    deploy:
      replicas: 2
    stop_grace_period: 30s
    restart: unless-stopped

  redis:
    image: redis:7-alpine
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 10

  postgres:
    image: postgres:16-alpine
    environment:
      POSTGRES_USER: printprep
      POSTGRES_PASSWORD: printprep
      POSTGRES_DB: printprep
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U printprep -d printprep"]
      interval: 5s
      timeout: 3s
      retries: 10

volumes:
  blobs:
  redis-data:
  postgres-data:
