# One image for every role of a swarm: `swarm node ROLE ...` (see docker-compose.yml).
# BASE is any image with Python 3.11+ and its venv module: the official python image
# by default, or a plain Debian with python3 and python3-venv (the containers tier
# builds one offline, docs/deployment.md). The project goes into a virtualenv, so the
# same steps work on both (a distribution's own Python refuses pip installs, PEP 668).
ARG BASE=python:3.11-slim
FROM ${BASE}
WORKDIR /app
COPY pyproject.toml README.md LICENSE ./
COPY swarm ./swarm
COPY configs ./configs
# PIP_OPTIONS: e.g. "--no-index --find-links /wheels" with a wheelhouse mounted at
# build time (podman build -v DIR:/wheels:ro), for a build that reaches no index.
ARG PIP_OPTIONS=""
RUN python3 -m venv /opt/swarm && /opt/swarm/bin/pip install --no-cache-dir ${PIP_OPTIONS} .
ENV PATH=/opt/swarm/bin:$PATH
ENTRYPOINT ["swarm"]
