# commserver: the robot radio emulator as a service.  Needs BuildKit (the default builder
# since Docker 23; DOCKER_BUILDKIT=1 on 20.10) for the secret mounts below.
#   docker build -t commserver .
#   docker run --cpus 2 -p 7100-7102:7100-7102 -e COMMSERVER_CONTROL_TOKEN=... commserver
# It runs a fleet: one worker process per CPU the container is given (--cpus, --cpuset-cpus;
# COMMSERVER_PROCS overrides it; 1 runs the single server, exactly `commserver serve`).
#
# Reproducible builds: every package is pinned in constraints.txt, and the base is this ARG;
# pin it by digest for a release:  --build-arg BASE_IMAGE=python:3.12-slim@sha256:<digest>
# Behind a mirror or a TLS-inspecting proxy (nothing of it is kept in the image):
#   --build-arg PIP_INDEX_URL=... --build-arg PIP_TRUSTED_HOST=...   (or HTTPS_PROXY=...)
#   --secret id=pip_cert,src=/path/to/ca-bundle.pem   --secret id=pip_conf,src=pip.conf
ARG BASE_IMAGE=python:3.12-slim

# --- the pinned dependencies in a venv: cached until constraints.txt changes -------------
FROM ${BASE_IMAGE} AS deps
ENV PYTHONDONTWRITEBYTECODE=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore
ARG PIP_INDEX_URL
ARG PIP_EXTRA_INDEX_URL
ARG PIP_TRUSTED_HOST
RUN python3 -m venv /opt/venv
COPY constraints.txt /tmp/constraints.txt
RUN --mount=type=secret,id=pip_cert --mount=type=secret,id=pip_conf \
    if [ -s /run/secrets/pip_cert ]; then export PIP_CERT=/run/secrets/pip_cert; fi; \
    if [ -s /run/secrets/pip_conf ]; then export PIP_CONFIG_FILE=/run/secrets/pip_conf; fi; \
    /opt/venv/bin/pip install --quiet --requirement /tmp/constraints.txt

# --- the package itself, built offline against those pins ----------------------------------
FROM deps AS app
# A C compiler for the keyed draws' optional extension (setup.py); only this build stage
# has it, the image ships the built module.  Where the build cannot install one (no
# package mirror reachable) the image still builds, and its draws run in pure Python:
# the same numbers, slower.
RUN (apt-get update -qq && apt-get install -y -qq --no-install-recommends gcc libc6-dev \
        >/dev/null && rm -rf /var/lib/apt/lists/*) \
    || echo "no C compiler in the build stage: the keyed draws will run in pure Python"
WORKDIR /src
COPY pyproject.toml setup.py README.md LICENSE ./
COPY src ./src
# --no-index: a dependency missing from constraints.txt fails here instead of floating.
RUN /opt/venv/bin/pip wheel --quiet --no-index --no-deps --no-build-isolation \
        --wheel-dir /wheels . \
    && /opt/venv/bin/pip install --quiet --no-index --dry-run /wheels/commserver-*.whl \
    && /opt/venv/bin/pip install --quiet --no-index --no-deps --no-warn-script-location --root /staging \
        /wheels/commserver-*.whl

# --- the venv as it ships: no pip, no setuptools -------------------------------------------
FROM deps AS venv
RUN /opt/venv/bin/pip uninstall --quiet --yes pip setuptools

# --- the image: the base, a user, the venv, then the package as its own small layer -------
FROM ${BASE_IMAGE}
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PATH=/opt/venv/bin:$PATH
RUN useradd --create-home --uid 10001 commserver
COPY --from=venv /opt/venv /opt/venv
COPY --from=app /staging/opt/venv /opt/venv

USER commserver
EXPOSE 7100 7101 7102 7180
# Every setting can also come from COMMSERVER_<NAME> variables (see the README).
ENV COMMSERVER_LOG_FORMAT=json
# Exposure (docs/security.md): the image binds 0.0.0.0, so the control endpoint and the
# panel need a control token from the network.  Pass COMMSERVER_CONTROL_TOKEN (from a
# secret store, never on a shared command line); without it the server makes one up at
# each start and logs it once, as the event control_token_generated (with the panel URL).
# The check below runs inside the container, on loopback: a made-up token is not needed
# there, one you set is (from the same variable).  Set ports with COMMSERVER_*_PORT, not
# flags, for the check to follow them.
HEALTHCHECK --interval=10s --timeout=5s --start-period=10s --retries=3 \
    CMD commserver ctl get_system --port "${COMMSERVER_CONTROL_PORT:-7102}" >/dev/null
# The front is PID 1: `docker stop`'s SIGTERM reaches it, and it stops every worker in
# order (each tells its clients shutting_down) before it exits 0.
ENTRYPOINT ["commserver", "fleet", "--host", "0.0.0.0"]
