#!/usr/bin/python3
"""Pipeline throughput at 4D-OCT rates (issue #22 item 3): a benchmark, not a test.

Replays a recorded session's volumes as fast as the readers take them (`octcal replay --rate 0
--restamp`) through the tip detection, the distortion correction and the estimator (with the
session's robot states and calibration control), and prints:
  - sustained volumes/s (volumes ÷ the replay's seconds) and the volumes lost (no tip came);
  - volume-to-tip latency, median and p95 (a tip's source time − its volume's restamped one),
    for the raw tips (tip detection) and the corrected ones (distortion correction);
  - the tip detection's RSS over time (peak, as a multiple of one volume's bytes);
  - per stage: the detection's own time per volume, and the replay alone (no subscriber);
  - the DDS bench's transport rate (octcal_dds_bench BM_DdsVolumeStream) in the same run, and
    the pipeline's rate as a fraction of it.

  record: tools/bench/pipeline_bench.py record --build build --out /tmp/full.pb --frames 6
  run:    tools/bench/pipeline_bench.py run --build build --session /tmp/full.pb --dataset DIR [--latest]
Run each under /work/coord/heavy on a shared machine.
"""
import argparse, json, os, signal, statistics, subprocess, sys, tempfile, threading, time


def services(build):
    return os.path.join(build, "services")


def octcal(build):
    return os.path.join(build, "tools", "octcal", "octcal")


def start(cmd, log):
    return subprocess.Popen(cmd, stdout=open(log + ".out", "w"), stderr=open(log + ".err", "w"))


def stop(procs):
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()


def wait_for_readers(build, domain, topic, readers, tries=30):
    for _ in range(tries):
        out = subprocess.run([octcal(build), "topics", "--wait", "1", "--domain", str(domain), "--json"],
                             capture_output=True, text=True).stdout
        for t in json.loads(out.splitlines()[0])["topics"]:
            if t["name"] == topic and t["readers"] >= readers:
                return
    sys.exit(f"{topic}: never {readers} readers on domain {domain}")


def rss_mib(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


def record(a):
    """A short full-size recording: a simulated random run through the live pipeline."""
    work = tempfile.mkdtemp(prefix="octcal_pipeline_bench_")
    run = a.dataset or os.path.join(work, "run")
    if not a.dataset:
        subprocess.run([octcal(a.build), "simulate", run, "--size", a.size, "--trajectory", "random",
                        "--frames", str(a.frames), "--seed", "3", "--json"], check=True, stdout=subprocess.DEVNULL)
    d = str(a.domain)
    s = services(a.build)
    procs = [start([f"{s}/octcal-recorder", "--out", a.out, "--zstd-level", str(a.zstd_level), "--domain", d],
                   os.path.join(work, "recorder"))]
    for name, extra in [("octcal-estimation", []), ("octcal-distortion", ["--model", run + "/dataset.json"]),
                        ("octcal-tip-detection", [])]:
        procs.append(start([f"{s}/{name}", *extra, "--domain", d], os.path.join(work, name)))
    wait_for_readers(a.build, a.domain, "octcal/oct/volume", 2)
    for name, extra in [("octcal-acquisition", ["--volume-readers", "2"]), ("octcal-robot", [])]:
        procs.append(start([f"{s}/{name}", "--dataset", run, *extra, "--domain", d], os.path.join(work, name)))
    live = subprocess.run([octcal(a.build), "calibrate", "--live", "--trajectory", "dataset", "--timeout", "900",
                           "--domain", d, "--json"], capture_output=True, text=True)
    print("live calibration:", live.stdout.strip()[:200] or live.stderr.strip()[-200:])
    stop(procs[:1])
    stop(procs[1:])
    print(open(os.path.join(work, "recorder.err")).read().strip().splitlines()[-1])
    print(f"dataset (for --dataset): {run}")


def percentile(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(round(q * (len(v) - 1))))]


def run(a):
    work = tempfile.mkdtemp(prefix="octcal_pipeline_bench_")
    d = str(a.domain)
    s = services(a.build)
    # The replay alone, nobody subscribed: its own cost per sample (read, decompress, republish).
    alone = json.loads(subprocess.run(
        [octcal(a.build), "replay", a.session, "--rate", "0", "--wait", "0", "--topics", "octcal/oct/volume",
         "--domain", str(a.domain + 1), "--json"], capture_output=True, text=True, check=True).stdout.splitlines()[0])
    volumes = alone["topics"]["octcal/oct/volume"] * a.repeat

    model = os.path.join(a.dataset, "dataset.json")
    procs = [start([f"{s}/octcal-estimation", "--domain", d], os.path.join(work, "estimation")),
             start([f"{s}/octcal-distortion", "--model", model, "--domain", d], os.path.join(work, "distortion"))]
    tip = start([f"{s}/octcal-tip-detection", "--domain", d, *(["--latest"] if a.latest else [])],
                os.path.join(work, "tip"))
    procs.append(tip)
    raw = start([octcal(a.build), "echo", "octcal/tip/raw", "--count", str(volumes), "--timeout", "600",
                 "--domain", d], os.path.join(work, "raw"))
    corrected = start([octcal(a.build), "echo", "octcal/tip/corrected", "--count", str(volumes), "--timeout", "600",
                       "--domain", d], os.path.join(work, "corrected"))
    wait_for_readers(a.build, a.domain, "octcal/tip/raw", 2)
    wait_for_readers(a.build, a.domain, "octcal/tip/corrected", 2)
    rss = []  # (s since the replay started, MiB)
    done = threading.Event()
    t0 = time.monotonic()

    def sample_rss():
        while not done.is_set():
            m = rss_mib(tip.pid)
            if m is not None:
                rss.append((time.monotonic() - t0, m))
            time.sleep(0.05)

    sampler = threading.Thread(target=sample_rss)
    rss_idle = rss_mib(tip.pid)
    sampler.start()
    seconds = 0.0
    for _ in range(a.repeat):  # back to back: the session's volumes again, restamped
        replay = json.loads(subprocess.run(
            [octcal(a.build), "replay", a.session, "--rate", "0", "--restamp", "--topics",
             "octcal/oct/volume,octcal/robot/state,octcal/calibration/control", "--domain", d, "--json"],
            capture_output=True, text=True, check=True).stdout.splitlines()[0])
        seconds += replay["seconds"]
    for e in (raw, corrected):
        try:
            e.wait(30)
        except subprocess.TimeoutExpired:
            e.send_signal(signal.SIGINT)
            e.wait(5)
    done.set()
    sampler.join()
    stop(procs)

    def tips(name):
        return [json.loads(l) for l in open(os.path.join(work, name + ".out")) if l.strip()]

    raw_tips, corrected_tips = tips("raw"), tips("corrected")
    rate = volumes / seconds
    lat_raw = [(t["header"]["source_time_ns"] - t["volume_time_ns"]) * 1e-6 for t in raw_tips]
    lat_cor = [(t["header"]["source_time_ns"] - t["volume_time_ns"]) * 1e-6 for t in corrected_tips]
    detect_ms = [t["detection_time_s"] * 1e3 for t in raw_tips]
    volume_mib = 512 * 128 * 1024 / 2**20 if a.volume_mib <= 0 else a.volume_mib
    peak = max(m for _, m in rss)

    bench = subprocess.run([os.path.join(a.build, "tools", "bench", "octcal_dds_bench"),
                            "--benchmark_filter=BM_DdsVolumeStream", "--benchmark_format=json"],
                           capture_output=True, text=True)
    dds_rate = None
    try:
        # The JSON comes first; the bench prints its ratios after it.
        for b in json.JSONDecoder().raw_decode(bench.stdout.lstrip())[0]["benchmarks"]:
            if b["name"].startswith("BM_DdsVolumeStream"):
                dds_rate = b["volumes_per_s"]
    except (ValueError, KeyError):
        pass

    print(f"session {a.session}: {volumes} volumes of {volume_mib:.0f} MiB")
    alone_ms = alone["seconds"] / (volumes / a.repeat) * 1e3
    print(f"  replay alone (no subscriber)        {alone_ms:8.1f} ms/volume")
    print(f"  sustained through the pipeline      {rate:8.2f} volumes/s ({seconds:.2f} s)")
    print(f"  lost (no raw / no corrected tip)    {volumes - len(raw_tips):8d} / {volumes - len(corrected_tips)}")
    print(f"  detection per volume, median / p95  {statistics.median(detect_ms):8.1f} / {percentile(detect_ms, 0.95):.1f} ms")
    print(f"  volume→raw tip, median / p95        {statistics.median(lat_raw):8.1f} / {percentile(lat_raw, 0.95):.1f} ms")
    if lat_cor:
        print(f"  volume→corrected tip, median / p95  {statistics.median(lat_cor):8.1f} / {percentile(lat_cor, 0.95):.1f} ms")
    print(f"  tip detection RSS idle / peak       {rss_idle:8.0f} / {peak:.0f} MiB = {peak / volume_mib:.2f} × a volume")
    print("  tip detection RSS over time (s: MiB) " +
          " ".join(f"{t:.1f}:{m:.0f}" for t, m in rss[::max(1, len(rss) // 12)]))
    if dds_rate:
        print(f"  DDS bench transport (same run)      {dds_rate:8.2f} volumes/s; pipeline = {rate / dds_rate:.2f} of it")
    else:
        print("  DDS bench did not run: " + bench.stderr.strip()[-300:])
    print(f"  per-stage bound (1 core each)       replay {1e3 / alone_ms:.1f}/s, "
          f"detection {1e3 / statistics.median(detect_ms):.1f}/s")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("--build", default="build")
    r.add_argument("--out", required=True)
    r.add_argument("--dataset", help="record this dataset's run (default: simulate one)")
    r.add_argument("--frames", type=int, default=6)
    r.add_argument("--size", default="full")
    r.add_argument("--zstd-level", type=int, default=1)
    r.add_argument("--domain", type=int, default=80)
    b = sub.add_parser("run")
    b.add_argument("--build", default="build")
    b.add_argument("--session", required=True)
    b.add_argument("--dataset", required=True, help="the recorded run's dataset folder (its distortion model)")
    b.add_argument("--repeat", type=int, default=3, help="replay the session this many times back to back")
    b.add_argument("--volume-mib", type=float, default=0, help="one volume's MiB (default: full size, 64)")
    b.add_argument("--domain", type=int, default=82)
    b.add_argument("--latest", action="store_true",
                   help="the tip detection's live mode (newest volume only): volumes it skips count as lost")
    a = p.parse_args()
    record(a) if a.cmd == "record" else run(a)


if __name__ == "__main__":
    main()
