#!/bin/bash
# The zstd level table of docs/streaming.md: zstd's own benchmark (one thread, >= 1 s per level,
# levels 1..9) over the raw voxels of NRRD volumes, concatenated (a gzip body is decompressed).
# Run under /work/coord/heavy on a shared machine.
#
# Usage: tools/bench/zstd_levels.sh FRAME.nrrd...
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: $0 FRAME.nrrd..." >&2; exit 2; }
raw=$(mktemp --suffix=.raw)
trap 'rm -f "$raw"' EXIT
/usr/bin/python3 - "$raw" "$@" <<'PY'
import gzip, sys
with open(sys.argv[1], "wb") as out:
    for path in sys.argv[2:]:
        head, sep, body = open(path, "rb").read().partition(b"\n\n")
        if not sep:
            sys.exit(f"{path}: no NRRD header (no blank line)")
        out.write(gzip.decompress(body) if b"encoding: gzip" in head else body)
PY
zstd --version
echo "$# volumes, $(stat -c %s "$raw") bytes; $(nproc) cores, $(lscpu | sed -n 's/^Model name: *//p')"
echo "level  compressed (ratio)  compress  decompress"
zstd -q -b1 -e9 -i1 "$raw" 2>&1 | grep -v "^bench"
