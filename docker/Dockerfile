# octcal on Debian 12, built from this checkout: every service and the command line in one image.
#   docker build -f docker/Dockerfile -t octcal .
#   docker run --rm octcal octcal simulate /tmp/run --size small    # the command line
#   docker run --rm octcal robot --help                             # a service, by its name
# docker/compose.yaml runs the operating room's four hosts from it, DDS Security on, each
# service with its own identity as secrets (docs/security.md). The Fast DDS profiles and the
# security templates are in /usr/share/octcal/deploy. Services that share volumes in memory (the
# acquisition and the distortion service on the OCT host) run with --ipc=host, which gives them
# the host's /dev/shm (with huge pages once deploy/tune-host.sh has run there), not Docker's
# private 64 MiB one.
FROM debian:12-slim
COPY . /src/octcal
RUN /src/octcal/tools/install-deps.sh \
 && OCTCAL_BUILD_DIR=/src/octcal/build /src/octcal/tools/build.sh \
 && cd /src/octcal/build \
 && install -m 0755 tools/octcal/octcal services/octcal-robot services/octcal-acquisition \
      services/octcal-tip-detection services/octcal-distortion services/octcal-estimation services/octcal-bridge \
      services/octcal-recorder /usr/local/bin/ \
 && install -m 0755 /src/octcal/docker/entrypoint.sh /usr/local/bin/octcal-entrypoint \
 && mkdir -p /usr/share/octcal && cp -r /src/octcal/deploy /usr/share/octcal/
# Secured by default: the credentials are mounted here (compose: secrets), the services refuse
# to start without them unless told --no-security.
ENV OCTCAL_SECURITY_DIR=/run/secrets/octcal \
    FASTRTPS_DEFAULT_PROFILES_FILE=/usr/share/octcal/deploy/fastdds_profiles.xml
WORKDIR /work
ENTRYPOINT ["octcal-entrypoint"]
CMD ["octcal", "--help"]
