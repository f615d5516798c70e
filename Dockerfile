# grasp-force: multi-stage build, slim runtime, non-root user, `serve` as entry point.
# The build stage runs the same command CI runs (`cargo build --release --locked`).

FROM rust:1.95-slim-bookworm AS build
WORKDIR /src
# Dependencies first, so that a source change does not rebuild them. Each bench gets a
# stub at its path in Cargo.toml: benches/<name>.rs, or benches/soak/main.rs for soak.
COPY Cargo.toml Cargo.lock ./
RUN mkdir -p src benches examples \
    && echo 'fn main() {}' > src/main.rs && touch src/lib.rs \
    && for bench in exact ep server quality structured soak/main latency watchers fairness batch; do \
        mkdir -p "$(dirname "benches/$bench")" && echo 'fn main() {}' > "benches/$bench.rs"; \
    done \
    && cargo fetch --locked
COPY build.rs ./
COPY src ./src
COPY web ./web
COPY api ./api
COPY benches ./benches
COPY examples ./examples
RUN cargo build --release --locked --bin grasp-force

FROM debian:bookworm-slim AS runtime
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --no-create-home --shell /usr/sbin/nologin grasp \
    && mkdir -p /var/lib/grasp-force && chown 10001:10001 /var/lib/grasp-force
COPY --from=build /src/target/release/grasp-force /usr/local/bin/grasp-force
COPY examples/*.json /usr/share/grasp-force/examples/
USER 10001:10001
EXPOSE 8080
# Inside the container the service must listen on every interface to be reachable
# through `docker run -p`; outside it the default bind stays 127.0.0.1.
ENV GRASP_FORCE_ADDR=0.0.0.0:8080
# Jobs outlive the container (--data-dir): mount a volume here (`docker run -v
# grasp-jobs:/var/lib/grasp-force`) so that a restarted container resumes them; without
# one Docker makes an anonymous volume, kept until the container is removed.
ENV GRASP_FORCE_DATA_DIR=/var/lib/grasp-force
VOLUME /var/lib/grasp-force
ENTRYPOINT ["grasp-force", "serve"]
