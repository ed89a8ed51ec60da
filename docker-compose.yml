# Production: PostgreSQL, Redis, S3-compatible storage (MinIO), the API behind a TLS
# proxy, a train worker (on GPUs with --profile gpu) and a CPU eval worker. Scale workers with
#   docker compose up -d --scale worker-eval=4
# and run more train workers on other GPU machines pointing at the same services.
# Required secrets come from the environment (an .env file beside this one):
#   BACKSEAT_SECRET_KEY, POSTGRES_PASSWORD, MINIO_ROOT_USER, MINIO_ROOT_PASSWORD, BACKSEAT_DOMAIN

name: backseat

x-backseat-env: &backseat-env
  BACKSEAT_ENV: production
  BACKSEAT_SECRET_KEY: ${BACKSEAT_SECRET_KEY:?set BACKSEAT_SECRET_KEY to a long random value}
  BACKSEAT_DATABASE_URL: postgresql+psycopg://backseat:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}@postgres:5432/backseat
  BACKSEAT_BROKER_URL: redis://redis:6379/0
  BACKSEAT_RESULT_BACKEND: redis://redis:6379/1
  # Longer than the longest training job: Redis redelivers an unacked task after this.
  BACKSEAT_BROKER_VISIBILITY_TIMEOUT_S: "43200"
  BACKSEAT_BROKER_UNACKED_RESTORE_INTERVAL_S: "60"
  # Workers re-queue jobs whose worker died (no heartbeat for this long) without waiting for Redis.
  BACKSEAT_JOB_STALE_AFTER_S: "120"
  BACKSEAT_STORAGE_URL: s3://backseat/data
  BACKSEAT_STORAGE_OPTIONS: '{"endpoint_url": "http://minio:9000"}'
  AWS_ACCESS_KEY_ID: ${MINIO_ROOT_USER:?set MINIO_ROOT_USER}
  AWS_SECRET_ACCESS_KEY: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD}
  BACKSEAT_LOG_LEVEL: INFO

x-backseat-image: &backseat-image
  image: backseat:latest
  build:
    context: .
    args:
      TORCH_INDEX_URL: ${TORCH_CPU_INDEX_URL:-}
  restart: unless-stopped

services:
  proxy:
    image: caddy:2
    restart: unless-stopped
    ports:
      - "80:80"
      - "443:443"
    environment:
      BACKSEAT_DOMAIN: ${BACKSEAT_DOMAIN:-localhost}
    volumes:
      - ./deploy/Caddyfile:/etc/caddy/Caddyfile:ro
      - caddy-data:/data
    depends_on:
      api:
        condition: service_healthy

  api:
    <<: *backseat-image
    # Migrations run first; the API starts only if they succeed.
    command: ["sh", "-c", "backseat db upgrade && uvicorn backend.main:app --host 0.0.0.0 --port 8000 --workers 4 --proxy-headers --forwarded-allow-ips=*"]
    environment: *backseat-env
    expose:
      - "8000"
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
      minio:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/auth/me').status"]
      interval: 15s
      timeout: 5s
      retries: 5
      start_period: 30s

  worker-train:
    <<: *backseat-image
    command: ["celery", "-A", "worker.celery_app", "worker", "-Q", "train", "-n", "train@%h", "-c", "1", "--loglevel", "INFO"]
    environment: *backseat-env
    depends_on:
      api:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "celery", "-A", "worker.celery_app", "inspect", "ping", "-d", "train@$$HOSTNAME", "--timeout", "5"]
      interval: 30s
      timeout: 10s
      retries: 3

  # The GPU training worker: `docker compose --profile gpu up -d` on a machine with the NVIDIA
  # container toolkit (scale the CPU one to 0 there: --scale worker-train=0). A job with
  # "processes": N trains on N of its GPUs with DistributedDataParallel (NCCL, one rank a GPU);
  # NCCL's ranks talk through shared memory, which Docker's default 64 MB would choke.
  worker-train-gpu:
    <<: *backseat-image
    profiles: ["gpu"]
    build:
      context: .
      args:
        TORCH_INDEX_URL: ${TORCH_CUDA_INDEX_URL:-}
    command: ["celery", "-A", "worker.celery_app", "worker", "-Q", "train", "-n", "train-gpu@%h", "-c", "1", "--loglevel", "INFO"]
    environment: *backseat-env
    shm_size: 8gb
    depends_on:
      api:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "celery", "-A", "worker.celery_app", "inspect", "ping", "-d", "train-gpu@$$HOSTNAME", "--timeout", "5"]
      interval: 30s
      timeout: 10s
      retries: 3
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: all
              capabilities: [gpu]

  worker-eval:
    <<: *backseat-image
    command: ["celery", "-A", "worker.celery_app", "worker", "-Q", "eval,celery", "-n", "eval@%h", "-c", "2", "--loglevel", "INFO"]
    environment: *backseat-env
    depends_on:
      api:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "celery", "-A", "worker.celery_app", "inspect", "ping", "-d", "eval@$$HOSTNAME", "--timeout", "5"]
      interval: 30s
      timeout: 10s
      retries: 3

  postgres:
    image: postgres:16
    restart: unless-stopped
    environment:
      POSTGRES_USER: backseat
      POSTGRES_DB: backseat
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD}
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U backseat -d backseat"]
      interval: 10s
      timeout: 5s
      retries: 5

  redis:
    image: redis:7
    restart: unless-stopped
    # appendonly: queued jobs survive a Redis restart.
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 10s
      timeout: 5s
      retries: 5

  minio:
    image: minio/minio:latest
    restart: unless-stopped
    command: ["server", "/data", "--console-address", ":9001"]
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:?set MINIO_ROOT_USER}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD}
    volumes:
      - minio-data:/data
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 10s
      timeout: 5s
      retries: 5

  minio-init:
    image: minio/mc:latest
    depends_on:
      minio:
        condition: service_healthy
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:?set MINIO_ROOT_USER}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:?set MINIO_ROOT_PASSWORD}
    entrypoint: ["sh", "-c", "mc alias set local http://minio:9000 $$MINIO_ROOT_USER $$MINIO_ROOT_PASSWORD && mc mb --ignore-existing local/backseat"]
    restart: "no"

volumes:
  postgres-data:
  redis-data:
  minio-data:
  caddy-data:
