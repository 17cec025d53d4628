#!/usr/bin/env bash
# The installable package: `cmake --install` of this build into a fresh prefix, then an
# out-of-tree consumer (tests/consumer) configured with find_package(octcal) only, built and run.
# Usage: package_test.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build="$1" source="$2"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
for f in bin/octcal bin/octcal-estimation share/octcal/deploy/fastdds_profiles.xml share/octcal/idl/octcal.idl \
         include/octcal/common/registration/registration.h lib/cmake/octcal/octcalConfig.cmake; do
  [ -e "$work/prefix/$f" ] || { echo "package_test: the install has no $f" >&2; exit 1; }
done
# The installed programs read the profiles installed beside them, not the source tree's: with
# those spoilt, a service must refuse to start and name the installed file.
profiles="$work/prefix/share/octcal/deploy/fastdds_profiles.xml"
echo "<not-a-profile" > "$profiles"
if (unset FASTRTPS_DEFAULT_PROFILES_FILE; timeout 30 "$work/prefix/bin/octcal-estimation" \
      > "$work/service.log" 2>&1); then
  echo "package_test: octcal-estimation started with spoilt installed profiles" >&2; exit 1
fi
grep -qF "$profiles" "$work/service.log" || {
  echo "package_test: octcal-estimation did not name the installed profiles:" >&2; cat "$work/service.log" >&2; exit 1; }
cp "$source/deploy/fastdds_profiles.xml" "$profiles"
cmake -S "$source/tests/consumer" -B "$work/consumer" -DCMAKE_PREFIX_PATH="$work/prefix" \
      -DCMAKE_BUILD_TYPE=Release > "$work/configure.log" || { cat "$work/configure.log" >&2; exit 1; }
cmake --build "$work/consumer" -j2 > "$work/build.log" || { cat "$work/build.log" >&2; exit 1; }
"$work/consumer/consumer"
