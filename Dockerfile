# One image for every role of a swarm: `swarm node ROLE ...` (see docker-compose.yml).
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md LICENSE ./
COPY swarm ./swarm
COPY configs ./configs
RUN pip install --no-cache-dir .
ENTRYPOINT ["swarm"]
