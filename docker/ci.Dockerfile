# CI image: the same install path as .ci/run (pip wheels of ROS 2 Kilted + colcon), so what CI
# tests is what this image runs. Build from the repository root:
#   docker build -f docker/ci.Dockerfile -t hopper-ci .   &&   docker run --rm hopper-ci
FROM python:3.11.7-slim-bookworm

# Build tools the setup step checks for (C/C++ compiler, cmake, make) and git for the workspace.
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      build-essential=12.9 \
      cmake=3.25.1-1 \
      git=1:2.39.5-0+deb12u2 \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /work/hopper
# Requirements first: the pinned wheels layer is reused until a pin changes.
COPY requirements/ requirements/
COPY src/hopper_core/pyproject.toml src/hopper_core/pyproject.toml
COPY . .

# Discovery stays inside the container's loopback; a run can pick its own domain.
ENV HOPPER_PYTHON=python3.11 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

RUN bash scripts/setup.sh

CMD ["make", "test"]
