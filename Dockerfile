# digital-eye: the face-detection HTTP service in a container.
#
#   docker build -t digital-eye .
#   docker run --rm -p 8000:8000 -e DIGITAL_EYE_WORKERS=2 digital-eye
#
# Two stages: `build` installs the package and its runtime dependencies into a venv
# (pip, setuptools and the build's downloads stay behind in that stage); the final stage
# is python:3.11-slim + that venv + models/, run as an unprivileged user. No compiler is
# needed: every dependency ships manylinux wheels (opencv-python-headless needs only
# glibc, no libGL). See docs/docker.md; scripts/container_test.sh builds and runs this
# very file in CI with podman.

# ---------------------------------------------------------------------------- build
FROM python:3.11-slim AS build

# Index settings for pip, for builders behind a mirror or an intercepting proxy
# (`--build-arg PIP_INDEX_URL=...`). They exist only in this stage: nothing of them
# reaches the final image. Unset by default, so a plain `docker build .` uses PyPI.
ARG PIP_INDEX_URL
ARG PIP_EXTRA_INDEX_URL
ARG PIP_TRUSTED_HOST
ARG PIP_CERT
ARG PIP_FIND_LINKS
ARG PIP_DEFAULT_TIMEOUT

ENV PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_ROOT_USER_ACTION=ignore

RUN python -m venv /opt/digital-eye/venv
ENV PATH=/opt/digital-eye/venv/bin:$PATH

WORKDIR /src

# The dependencies first, from pyproject.toml alone, so that this (slow) layer is
# rebuilt only when the dependency list changes, not on every source edit.
COPY pyproject.toml ./
RUN python -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" \
        > /tmp/requirements.txt \
    && cat /tmp/requirements.txt \
    && pip install --only-binary=:all: -r /tmp/requirements.txt

# Then the package itself (.dockerignore keeps the context to what the build needs),
# with the optional CNN backend (the yuface wheel) unless built with --build-arg EXTRAS=
ARG EXTRAS=cnn
COPY . ./
RUN pip install --only-binary=yuface ".${EXTRAS:+[$EXTRAS]}" \
    && pip uninstall -y -q pip setuptools wheel \
    && digital-eye --help > /dev/null

# ---------------------------------------------------------------------------- runtime
FROM python:3.11-slim

LABEL org.opencontainers.image.title="digital-eye" \
      org.opencontainers.image.description="Foveated face search (Butko & Movellan) as an HTTP service" \
      org.opencontainers.image.licenses="MIT"

# An unprivileged user with a fixed uid/gid, no login shell and no home.
RUN groupadd --gid 10001 digitaleye \
    && useradd --uid 10001 --gid digitaleye --no-create-home --no-log-init \
        --home-dir /nonexistent --shell /usr/sbin/nologin digitaleye

COPY --from=build /opt/digital-eye/venv /opt/digital-eye/venv
# The models are baked in, read-only for the service user (owned by root).
COPY models/ /opt/digital-eye/models/

# Every DIGITAL_EYE_* variable is read by service/settings.py; these are the container's
# defaults, all overridable with `docker run -e`.
ENV PATH=/opt/digital-eye/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    DIGITAL_EYE_MODEL_DIR=/opt/digital-eye/models/genki-haar \
    DIGITAL_EYE_CNN_MODEL_DIR=/opt/digital-eye/models/genki-cnn \
    DIGITAL_EYE_HOST=0.0.0.0 \
    DIGITAL_EYE_PORT=8000 \
    DIGITAL_EYE_WORKERS=1

USER 10001:10001
WORKDIR /opt/digital-eye
EXPOSE 8000

# Liveness from inside the container, on whatever port DIGITAL_EYE_PORT says
# (python's urllib: the slim image has no curl). Any non-2xx/3xx or timeout = unhealthy.
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:%s/healthz' % os.environ.get('DIGITAL_EYE_PORT', '8000'), timeout=4)"]

# exec: the server becomes PID 1 and gets SIGTERM from `docker stop` directly.
CMD ["sh", "-c", "exec digital-eye serve --host \"$DIGITAL_EYE_HOST\" --port \"$DIGITAL_EYE_PORT\" --workers \"$DIGITAL_EYE_WORKERS\""]
