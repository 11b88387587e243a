# avdrl's binaries on Debian 12 (bookworm), for deploy/k8s/. Both stages build on the base image
# deploy/k8s/make_base_image.sh makes from Debian's archive (no registry needed). From the
# repository root:
#   deploy/k8s/make_base_image.sh
#   podman build --network host -f deploy/k8s/Dockerfile -t avdrl:latest .
# (Dockerfile.prebuilt packs the binaries of an existing build/ instead of compiling; docs/deployment.md 4.)
# The build stage installs scripts/setup.sh's packages and builds portable binaries (no
# -march=native); the runtime image holds the binaries and the shared libraries they load.
# Keys and configs are not part of the image: they come from the Secret and the ConfigMap.
FROM localhost/avdrl-base:bookworm AS build
WORKDIR /src
COPY . .
RUN scripts/setup.sh --deps \
 && cmake -S . -B /build -DCMAKE_BUILD_TYPE=Release -DAVDRL_NATIVE=OFF -DAVDRL_BUILD_TESTS=OFF \
          -DAVDRL_BUILD_BENCHMARKS=OFF \
 && cmake --build /build -j"$(nproc)" \
 && cmake --install /build --prefix /opt/avdrl

FROM localhost/avdrl-base:bookworm
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      libzmq5 libprotobuf32 libabsl20220623 libspdlog1.10 libfmt9 libprometheus-cpp-core1.0 \
      libcivetweb1 libcairo2 libonnx1 gnuplot-nox graphviz tini ca-certificates \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --gid 10001 avdrl && useradd --uid 10001 --gid 10001 --home-dir /var/lib/avdrl --create-home avdrl
COPY --from=build /opt/avdrl/bin/ /usr/local/bin/
USER 10001:10001
WORKDIR /var/lib/avdrl
# trainer 5555 (PULL), weights 5556 (PUB), control 5557 (ROUTER), learner metrics 9100, actor metrics 9101
EXPOSE 5555 5556 5557 9100 9101
ENTRYPOINT ["/usr/bin/tini", "--"]
CMD ["avdrl-learner", "--help"]
