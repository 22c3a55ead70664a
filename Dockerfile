# GraspQ HTTP service: `docker build -t graspq .` then
#   docker run -p 8000:8000 -v graspq-data:/data graspq
# Settings: flags below, or GRASPQ_* environment variables (e.g. -e GRASPQ_MAX_CONTACTS=32).
FROM python:3.11-slim AS build
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
# compilers only for packages without a wheel for this platform; not in the final image
RUN apt-get update && apt-get install -y --no-install-recommends build-essential \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY pyproject.toml README.md ./
# one folder per layer, mapped into the graspq package by pyproject.toml
COPY graspq ./graspq
COPY solvers ./solvers
COPY meshes ./meshes
COPY sim ./sim
COPY api ./api
COPY service ./service
COPY batch ./batch
COPY client ./client
RUN python -m venv /opt/graspq && /opt/graspq/bin/pip install .
# compile the single-grasp kernels (numba) at build time into a cache the service's user can
# write to (numba skips a cache directory it cannot write, and would compile again, 7-20 s, at
# every container start); on a CPU unlike the build's it compiles again into the same place
ENV NUMBA_CACHE_DIR=/opt/graspq/numba-cache
RUN /opt/graspq/bin/python -c "from graspq import solvers; solvers.warm_up()"

FROM python:3.11-slim
# libgomp: the OpenMP runtime some numeric wheels link against
RUN apt-get update && apt-get install -y --no-install-recommends libgomp1 \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --home-dir /data graspq \
    && mkdir -p /data && chown graspq /data
COPY --from=build /opt/graspq /opt/graspq
RUN chown -R graspq /opt/graspq/numba-cache
ENV PATH=/opt/graspq/bin:$PATH PYTHONUNBUFFERED=1 NUMBA_CACHE_DIR=/opt/graspq/numba-cache
USER graspq
VOLUME /data
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=3s --start-period=10s \
    CMD python -c "import urllib.request,sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/readyz', timeout=2).status != 200)"
CMD ["graspq", "serve", "--host", "0.0.0.0", "--port", "8000", "--data-dir", "/data"]
