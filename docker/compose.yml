# roughgas with docker compose (run from the repository root):
#
#   docker compose -f docker/compose.yml up --build
#   docker compose -f docker/compose.yml up --scale worker=4      # more extra workers
#
# `server` is the API with its own supervised workers; `worker` is a service of extra worker
# processes (roughgas-worker) claiming jobs from the same SQLite database on the shared volume.
# Set ROUGHGAS_API_TOKEN in the environment (or an .env file) to protect submitting and
# cancelling.
name: roughgas

x-common: &common
  image: roughgas:latest
  restart: unless-stopped
  volumes:
    - roughgas-data:/data
  environment: &env
    ROUGHGAS_DB: /data/roughgas.db
    ROUGHGAS_API_TOKEN: ${ROUGHGAS_API_TOKEN:-}
    ROUGHGAS_LEASE_S: "30"

services:
  server:
    <<: *common
    build:
      context: ..
      dockerfile: docker/Dockerfile
    command: ["roughgas-server", "--workers", "2"]
    environment:
      <<: *env
      ROUGHGAS_HOST: 0.0.0.0
      ROUGHGAS_PORT: "8000"
    ports:
      - "${ROUGHGAS_PUBLISH:-127.0.0.1:8000}:8000"

  worker:
    <<: *common
    command: ["roughgas-worker"]
    healthcheck:
      disable: true  # the image's check asks the API, which runs in `server` only
    depends_on:
      server:
        condition: service_healthy
    deploy:
      replicas: 2

volumes:
  roughgas-data:
