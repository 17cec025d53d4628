#!/usr/bin/python3
"""Side-by-side views of OCT volumes (NRRD, uint8): an en-face maximum-intensity projection and
the B-scan (fixed y) and cross-section (fixed x) through the brightest voxels, one row per
volume, in millimetres of the volume's header. For docs/simulation.md:

    /usr/bin/python3 tools/plot_volume_views.py OUT.png LABEL=VOLUME.nrrd [LABEL=VOLUME.nrrd ...]
        [--skip-rows N]   leave the top N depth rows out of the en-face projection (artefact rows)
        [--mark LABEL:NAME:x,y,z ...]  draw a point (raw mm, header spacings) on LABEL's views;
                          the B-scan and section then pass through the first mark of that row

Reads raw or gzip NRRD with any `labels` order of z, x, y (docs/design.md §3)."""

import argparse
import gzip

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_nrrd(path):
    """The volume as an array indexed [y, x, z] and its spacings (dx, dy, dz) in mm."""
    with open(path, "rb") as f:
        raw = f.read()
    end = raw.find(b"\n\n")
    if end < 0:
        raise SystemExit(f"{path}: no NRRD header")
    fields = {}
    for line in raw[:end].decode("ascii", "replace").split("\n")[1:]:
        if line.startswith("#") or ":" not in line:
            continue
        key, value = line.split(":", 1)
        fields[key.strip()] = value.strip()
    if fields.get("type") not in ("uint8", "unsigned char", "uchar"):
        raise SystemExit(f"{path}: only uint8 volumes are drawn (type {fields.get('type')})")
    sizes = [int(s) for s in fields["sizes"].split()]
    spacings = [float(s) for s in fields["spacings"].split()]
    labels = [s.strip('"') for s in fields.get("labels", '"z" "x" "y"').split()]
    body = raw[end + 2:]
    if fields.get("encoding") == "gzip":
        body = gzip.decompress(body)
    data = np.frombuffer(body, dtype=np.uint8)[: int(np.prod(sizes))].reshape(sizes[::-1])
    order = labels[::-1]  # numpy axes, slowest first
    data = np.transpose(data, [order.index("y"), order.index("x"), order.index("z")])
    spacing = dict(zip(labels, spacings))
    return data, (spacing["x"], spacing["y"], spacing["z"])


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out")
    parser.add_argument("volumes", nargs="+", help="LABEL=VOLUME.nrrd")
    parser.add_argument("--skip-rows", type=int, default=0)
    parser.add_argument("--mark", action="append", default=[])
    parser.add_argument("--dpi", type=int, default=62)
    args = parser.parse_args()
    marks = {}
    for m in args.mark:
        try:
            label, name, xyz = m.split(":")
            marks.setdefault(label, []).append((name, [float(c) for c in xyz.split(",")]))
        except ValueError:
            raise SystemExit(f"--mark {m}: expected LABEL:NAME:x,y,z")
    rows = []
    for item in args.volumes:
        label, _, path = item.partition("=")
        rows.append((label, *read_nrrd(path)))
    fig, axes = plt.subplots(len(rows), 3, figsize=(13, 3.6 * len(rows)), squeeze=False,
                             gridspec_kw={"width_ratios": [1, 1.4, 1.4]})
    for r, (label, v, (dx, dy, dz)) in enumerate(rows):
        ny, nx, nz = v.shape
        below = v[:, :, args.skip_rows:]
        mip = below.max(axis=2)
        # The B-scan and the cross-section that cut the most A-scans with a bright sample (the
        # needle; a streaked A-scan counts once).
        bright = (below >= 128).any(axis=2)
        j = int(np.argmax(bright.sum(axis=1)))
        i = int(np.argmax(bright.sum(axis=0)))
        row_marks = marks.get(label, [])
        if row_marks:
            x, y, _ = row_marks[0][1]
            j, i = min(ny - 1, max(0, round(y / dy))), min(nx - 1, max(0, round(x / dx)))
        ax = axes[r, 0]
        ax.imshow(mip, cmap="gray", vmin=0, vmax=255, origin="upper", extent=[0, nx * dx, ny * dy, 0])
        ax.axhline(j * dy, color="tab:orange", lw=0.8)
        ax.axvline(i * dx, color="tab:cyan", lw=0.8)
        ax.set_title(f"{label}: en-face MIP (z ≥ row {args.skip_rows})", fontsize=9)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax = axes[r, 1]
        ax.imshow(v[j, :, :].T, cmap="gray", vmin=0, vmax=255, aspect="auto", extent=[0, nx * dx, nz * dz, 0],
                  interpolation="nearest")
        ax.set_title(f"B-scan y = {j * dy:.2f} mm (orange)", fontsize=9)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("z (mm)")
        ax = axes[r, 2]
        ax.imshow(v[:, i, :].T, cmap="gray", vmin=0, vmax=255, aspect="auto", extent=[0, ny * dy, nz * dz, 0],
                  interpolation="nearest")
        ax.set_title(f"section x = {i * dx:.2f} mm (cyan)", fontsize=9)
        ax.set_xlabel("y (mm)")
        ax.set_ylabel("z (mm)")
        for n, (name, (x, y, z)) in enumerate(row_marks):
            style = dict(marker="+x*"[n % 3], s=60, color=["tab:red", "tab:green", "tab:purple"][n % 3], label=name)
            axes[r, 0].scatter([x], [y], **style)
            axes[r, 1].scatter([x], [z], **style)
            axes[r, 2].scatter([y], [z], **style)
        if row_marks:
            axes[r, 0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(args.out, dpi=args.dpi)


if __name__ == "__main__":
    main()
