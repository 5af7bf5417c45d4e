# roughgas on a Dask cluster with docker compose: an override of compose.yml (from the
# repository root)
#
#   docker compose -f docker/compose.yml -f docker/compose.dask.yml up --build
#   docker compose -f docker/compose.yml -f docker/compose.dask.yml up --scale dask-worker=4
#
# `scheduler` is a Dask scheduler (dashboard on 127.0.0.1:8787), `dask-worker` a scalable service
# of Dask workers (one thread each), both from the server's image, so that every worker runs the
# server's kernel version.  The server runs a roughgas-dispatcher instead of its local workers;
# the database stays on the server's volume (the Dask workers need none), and compose.yml's extra
# local workers are scaled to none.
x-dask: &dask
  image: roughgas:latest
  restart: unless-stopped
  healthcheck:
    disable: true  # the image's check asks the roughgas API, which runs in `server` only
  environment:
    DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES: "0"  # roughgas counts the attempts

services:
  server:
    environment:
      ROUGHGAS_EXECUTOR: dask
      ROUGHGAS_DASK_SCHEDULER: tcp://scheduler:8786
    depends_on:
      - scheduler

  worker:
    deploy:
      replicas: 0

  scheduler:
    <<: *dask
    command: ["dask", "scheduler", "--port", "8786", "--dashboard-address", ":8787"]
    ports:
      - "${ROUGHGAS_DASK_DASHBOARD:-127.0.0.1:8787}:8787"

  dask-worker:
    <<: *dask
    command: ["dask", "worker", "tcp://scheduler:8786", "--nthreads", "1"]
    depends_on:
      - scheduler
    deploy:
      replicas: 2
