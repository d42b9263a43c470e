# gsh-server image: build on debian:bookworm, run on debian:bookworm-slim with runtime libraries
# only. Build from the repository root:
#   docker build -f docker/Dockerfile -t gsh .
#   podman build --format docker -f docker/Dockerfile -t gsh .   (docker format keeps HEALTHCHECK)
# Configuration is by GSH_* environment variables (docker/README.md); another model bundle is
# served by mounting it and pointing GSH_MODEL at it.

FROM debian:bookworm AS build
WORKDIR /src
# Dependencies first, so that editing the sources does not reinstall them.
COPY scripts/setup.sh scripts/setup.sh
RUN bash scripts/setup.sh build && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cmake -S . -B /build -G Ninja -Wno-dev -DCMAKE_BUILD_TYPE=Release -DGSH_BUILD_TESTS=OFF \
 && cmake --build /build -j "$(nproc)" --target gsh-server gsh-client gsh-train gsh-eval \
 && install -D -m 0755 -t /out /build/server/gsh-server /build/client/gsh-client \
      /build/models/gsh-train /build/models/gsh-eval \
 && strip --strip-unneeded /out/*

FROM debian:bookworm-slim
LABEL org.opencontainers.image.title="gsh" \
      org.opencontainers.image.description="gRPC service classifying 3D point clouds with Global Structure Histograms (gsh.v1.Classifier)" \
      org.opencontainers.image.base.name="docker.io/library/debian:bookworm-slim"
# The Debian packages owning the libraries the four binaries link (objdump -p NEEDED, dpkg -S);
# apt brings their own dependencies. Debian's libpcl-surface1.13 and libpcl-io1.13 depend on VTK
# 9.1, and it on Mesa with LLVM: most of the image's size.
RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends \
      libpcl-common1.13 libpcl-features1.13 libpcl-io1.13 libpcl-octree1.13 libpcl-search1.13 \
      libpcl-surface1.13 libsvm3 libprotobuf32 libgrpc++1.51 libgrpc29 \
      libabsl20220623 libspdlog1.10 libfmt9 libprometheus-cpp-core1.0 libprometheus-cpp-pull1.0 \
      >/dev/null \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/* /var/log/apt /var/log/dpkg.log \
 && useradd --uid 10001 --user-group --home-dir /nonexistent --no-create-home \
      --shell /usr/sbin/nologin gsh
COPY --from=build /out/ /usr/local/bin/
COPY models/default.gshm /models/default.gshm

ENV GSH_MODEL=/models/default.gshm \
    GSH_ADDRESS=0.0.0.0:50051 \
    GSH_METRICS_ADDRESS=0.0.0.0:9464 \
    GSH_LOG_FORMAT=json
# Numeric, so that Kubernetes' runAsNonRoot can verify it.
USER 10001:10001
EXPOSE 50051 9464
HEALTHCHECK --interval=10s --timeout=5s --start-period=30s --retries=3 \
  CMD ["gsh-client", "--address", "localhost:50051", "--timeout", "3", "health"]
# SIGTERM: health turns NOT_SERVING, in-flight calls get GSH_DRAIN_SECONDS, exit status 0.
STOPSIGNAL SIGTERM
ENTRYPOINT ["gsh-server"]
