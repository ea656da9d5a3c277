# One image for every service of docker-compose.yml: the dask scheduler, the workers and the
# client that submits a sweep. Workers need only `workers` (they run workers.run_chunk); the
# client writes the zarr store. Build: docker compose build
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    NUMBA_CACHE_DIR=/tmp/numba-cache

WORKDIR /app
COPY pyproject.toml README.md ./
COPY workers ./workers
COPY pipeline ./pipeline
COPY catalogs ./catalogs
COPY examples ./examples
# bokeh only for the scheduler's dashboard (not a dependency of the package itself)
RUN pip install . "bokeh>=3.1" && mkdir -p /data
# compile the numba kernel once into NUMBA_CACHE_DIR (everything a sweep needs), so that no
# container compiles it again (a host with another CPU model recompiles once per cache dir;
# workers sharing a cache volume compile once between them: a file lock in the cache dir)
RUN gearatlas warmup

# the client writes the atlas here (a named volume shared by the services)
VOLUME ["/data"]
CMD ["gearatlas", "--help"]
