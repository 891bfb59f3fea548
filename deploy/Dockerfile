# One image for every auvwm service (server, proxy, vehicle, allocator, monitor); the
# compose file picks the daemon with its `command`. Build from the repository root:
#   docker build -f deploy/Dockerfile -t auvwm:latest .
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /app

# Dependencies first, so that editing the code does not reinstall them.
COPY pyproject.toml README.md ./
COPY auvwm/__init__.py auvwm/__init__.py
RUN pip install --upgrade pip && pip install .  && pip uninstall -y auvwm

COPY . .
RUN pip install --no-deps . \
    && useradd --create-home --uid 10001 auvwm \
    && mkdir -p /data /results \
    && chown auvwm:auvwm /data /results
USER auvwm

# The scenario files are read relative to /app (e.g. scenarios/paper.toml).
CMD ["auvwm", "--help"]
