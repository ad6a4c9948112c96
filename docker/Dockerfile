# Debian 12 image with the workspace built by the same install step that CI runs.
#   docker build -f docker/Dockerfile -t project1 .
#   docker run --rm project1 make demo
#   docker run --rm -v "$PWD/../shared:/shared:ro" project1 make test
FROM debian:bookworm

ENV DEBIAN_FRONTEND=noninteractive LANG=C.UTF-8
RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends make git ca-certificates procps \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /workspace
COPY scripts/install_deps.sh scripts/install_rosbags.sh scripts/
RUN bash scripts/install_deps.sh && rm -rf /var/lib/apt/lists/*

COPY . /workspace
RUN make build

CMD ["make", "demo"]
