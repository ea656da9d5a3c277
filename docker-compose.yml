# A dask cluster (one scheduler, two single-threaded workers) and a client that submits the demo
# sweep to it, all from the one Dockerfile. The client is the only writer of the store, which
# lives on the shared volume at /data:
#   docker compose up --build          # runs the demo sweep, then the client exits
#   docker compose run --rm client gearatlas status /data/atlas.zarr
# The scheduler dashboard is published on the host's loopback only: http://127.0.0.1:8787
x-gearatlas: &gearatlas
  build: .            # one Dockerfile, one image (the build cache makes the repeats instant)
  image: gearatlas:latest
  volumes:
    - atlas:/data
  environment:        # pipeline.run.CLUSTER_CONFIG, the embedded cluster's quiet dask settings
    DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED: "False"
    DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL: "500ms"
    DASK_DISTRIBUTED__WORKER__MEMORY__MONITOR_INTERVAL: "500ms"
    DASK_DISTRIBUTED__ADMIN__SYSTEM_MONITOR__INTERVAL: "1s"
    MALLOC_MMAP_THRESHOLD_: "33554432"   # inherited by the worker processes

services:
  scheduler:
    <<: *gearatlas
    command: ["dask", "scheduler"]
    ports:
      - "127.0.0.1:8787:8787"
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 8786), 2)"]
      interval: 2s
      timeout: 3s
      retries: 30

  worker-1:
    <<: *gearatlas
    command: ["dask", "worker", "tcp://scheduler:8786", "--nthreads", "1"]
    depends_on:
      scheduler:
        condition: service_healthy

  worker-2:
    <<: *gearatlas
    command: ["dask", "worker", "tcp://scheduler:8786", "--nthreads", "1"]
    depends_on:
      scheduler:
        condition: service_healthy

  client:
    <<: *gearatlas
    command: ["gearatlas", "submit", "examples/demo.toml", "--scheduler", "tcp://scheduler:8786",
              "--store", "/data/atlas.zarr"]
    working_dir: /app
    depends_on:
      scheduler:
        condition: service_healthy
      worker-1:
        condition: service_started
      worker-2:
        condition: service_started

volumes:
  atlas:
