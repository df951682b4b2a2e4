# needle-twin's image, for studies on a cluster (deploy/README.md): Debian 12
# slim, the release binary built on the host, the assets and the study
# files, a user that is not root.
#
#   cargo build --release
#   podman build -t needle-twin:0.2.0 -f Containerfile .
#
# Where no registry is reachable, the same base made from Debian's packages
# (deploy/README.md, "Without a registry"):
#   podman build --build-arg BASE=localhost/debian:bookworm-minbase ...
ARG BASE=docker.io/library/debian:bookworm-slim
FROM ${BASE}

# The binary links only glibc (2.36, Debian 12's) and its own crates.
COPY target/release/needle-twin /usr/local/bin/needle-twin
# The repository's layout under /study, so that the study files' relative
# paths (deploy/study-1000.toml names ../assets/scenario.toml, which names
# ../urdf/needle_guide.urdf) resolve as they do in a checkout.
COPY assets /study/assets
COPY urdf /study/urdf
COPY deploy/study-1000.toml /study/deploy/study-1000.toml

RUN useradd --system --uid 10001 --user-group --home-dir /study --no-create-home \
        --shell /usr/sbin/nologin twin \
    && mkdir -p /results && chown twin:twin /results \
    && needle-twin --version
USER 10001:10001
WORKDIR /study
VOLUME ["/results"]
ENTRYPOINT ["needle-twin"]
CMD ["--help"]
