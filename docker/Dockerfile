# octcal on Debian 12, built from this checkout:
#   docker build -f docker/Dockerfile -t octcal .
#   docker run --rm octcal octcal simulate /tmp/run --size small
FROM debian:12-slim
COPY . /src/octcal
RUN /src/octcal/tools/install-deps.sh \
 && OCTCAL_BUILD_DIR=/src/octcal/build /src/octcal/tools/build.sh \
 && install -m 0755 /src/octcal/build/tools/octcal/octcal /usr/local/bin/octcal
WORKDIR /work
ENTRYPOINT []
CMD ["octcal", "--help"]
