# One image for the API and both workers; the command picks the role.
# Build args pick the torch build: TORCH_INDEX_URL is PyTorch's wheel index for the CPU
# or for your CUDA version (empty: the default build from the package index).
FROM python:3.11-slim AS base
ARG TORCH_VERSION=2.13.0
ARG TORCH_INDEX_URL=""
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1
RUN apt-get update && apt-get install -y --no-install-recommends libgl1 libglib2.0-0 nodejs npm \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /app
RUN pip install --no-cache-dir "torch==${TORCH_VERSION}" ${TORCH_INDEX_URL:+--index-url "$TORCH_INDEX_URL"}
# Two distributions of one checkout: the core (backseat/) and the service, backseat-server
# (server/pyproject.toml: backend/ and worker/, and the entry point that adds `backseat serve`, ...)
COPY pyproject.toml README.md ./
COPY server/pyproject.toml server/
COPY backseat backseat
COPY backend backend
COPY worker worker
# the Donkeycar pilot part that GET /api/models/{id}/export?format=donkeycar-part serves
COPY deploy/donkeycar deploy/donkeycar
COPY migrations migrations
COPY alembic.ini ./
# Editable, as `make install` does: the service reads alembic.ini, migrations/ and frontend/dist
# beside backend/ in /app (a copy in site-packages would look for them there).
RUN pip install --no-cache-dir -e ".[s3]" -e ./server
COPY frontend frontend
RUN cd frontend && npm ci && npm run build && rm -rf node_modules
RUN useradd --create-home backseat && mkdir -p /data && chown backseat /data
USER backseat
ENV BACKSEAT_DATA_DIR=/data
EXPOSE 8000
CMD ["sh", "-c", "backseat db upgrade && uvicorn backend.main:app --host 0.0.0.0 --port 8000 --workers 4 --proxy-headers --forwarded-allow-ips='*'"]
