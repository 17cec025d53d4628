# octcal on Debian 12, built from this checkout:
#   docker build -f docker/Dockerfile -t octcal .
#   docker run --rm octcal octcal simulate /tmp/run --size small
# The services exchange volumes through /dev/shm (the acquisition's pool holds four 64 MiB
# volumes): run their containers with --ipc=host, which gives them the host's /dev/shm (with
# huge pages once deploy/tune-host.sh has run there), not Docker's private 64 MiB one.
FROM debian:12-slim
COPY . /src/octcal
RUN /src/octcal/tools/install-deps.sh \
 && OCTCAL_BUILD_DIR=/src/octcal/build /src/octcal/tools/build.sh \
 && install -m 0755 /src/octcal/build/tools/octcal/octcal /usr/local/bin/octcal
WORKDIR /work
ENTRYPOINT []
CMD ["octcal", "--help"]
