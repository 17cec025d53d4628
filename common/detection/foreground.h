#pragma once

/// @file
/// The detector's foreground (paper §III-B steps 1–2) without filtering the whole volume.
///
/// The paper thresholds every B-scan j at T_j = mean_j + k·std_j and filters the binary image
/// with a 3×3 median and a 3×3 Gaussian (then > 127), all of it, although only the needle and
/// the tissue's top surface are ever used. Here:
///   1. ScanVolume: one streaming pass gives every B-scan's mean and standard deviation (with
///      the artefact rows as 0, as the paper pipeline sees them), the artefact rows, and the
///      largest sample of every 64-sample chunk of every A-scan;
///   2. LazyForeground: the filtered binary volume, computed 64 depth samples (one cache line)
///      at a time and only where asked; a chunk whose largest sample is not above its B-scan's
///      threshold is known to be empty without being read.
/// The result is bit-for-bit the one of cv::threshold, cv::medianBlur (3×3, border replicate)
/// and cv::GaussianBlur (3×3, σ from the size, border reflect-101) then > 127: the Gaussian of
/// a 0/255 image is 255·n/16 with n = Σ w_a·w_b·m (w = 1, 2, 1), rounded half up, so it exceeds
/// 127 exactly when n ≥ 8; the median of nine bits is 1 when at least five are.

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <functional>
#include <memory>
#include <vector>

#include "common/volume/volume.h"

namespace octcal {

/// Samples per chunk: one 64-bit word of the foreground, one cache line of an A-scan.
inline constexpr int kChunkSamples = 64;

struct VolumeScan {
  int chunks = 0;                       ///< Per A-scan: ⌈Nz / 64⌉.
  std::vector<bool> artifact_row;       ///< Per depth sample k.
  std::vector<double> mean, stddev;     ///< Per B-scan j, artefact rows counted as 0.
  std::vector<std::uint8_t> chunk_max;  ///< Largest sample of chunk c of A-scan (i, j): [(j·Nx + i)·chunks + c].
  std::vector<std::uint16_t> bright;    ///< Scratch: per B-scan and row, the A-scans bright there.
};

/// Artefact rows: depth rows with a sample ≥ `artifact_level` in more than `artifact_fraction`
/// of all A-scans, each widened by two rows (their flanks); none when the fraction is ≤ 0.
/// Mean and standard deviation per B-scan as cv::meanStdDev computes them, over the B-scan with
/// its artefact rows set to 0. Parallel over B-scans on `threads` threads.
/// Throws std::invalid_argument when the volume is not uint8.
/// Fills *scan, reusing its memory (a stream of volumes then costs no page faults).
void ScanVolume(const Volume& volume, double artifact_fraction, double artifact_level, int threads, VolumeScan* scan);
VolumeScan ScanVolume(const Volume& volume, double artifact_fraction, double artifact_level, int threads);

/// The same, with the artefact rows expected to be `expected_rows` (one flag per depth sample;
/// e.g. the previous volume's: fixed-pattern rows persist), which lets every B-scan's statistics
/// be final as soon as it is read: `after_bscan(j, mean_j, stddev_j)` (may be empty) is called
/// on the scanning thread then, while the B-scan's bytes are still in cache, with its statistics
/// without the expected rows. Returns true when the volume's artefact rows are the expected ones
/// (the statistics passed are the scan's); false when they differ (the scan's statistics are
/// then computed again with the volume's rows). Throws std::invalid_argument like the above, or
/// when expected_rows does not have Nz flags.
using BScanScanned = std::function<void(int j, double mean, double stddev)>;
bool ScanVolume(const Volume& volume, double artifact_fraction, double artifact_level, int threads, VolumeScan* scan,
                const std::vector<bool>& expected_rows, const BScanScanned& after_bscan);

/// Sizes *scan for a volume of geometry g (chunks, chunk maxima, statistics), as ScanVolume does
/// before its pass: a LazyForeground can be built on it, and the pass then fills it in place.
void ShapeScan(const VolumeGeometry& g, VolumeScan* scan);

/// cv::meanStdDev's arithmetic on Σv and Σv² over `samples` samples.
void BScanMeanStd(std::uint64_t sum, std::uint64_t sum_sq, std::size_t samples, double* mean, double* stddev);

/// The binary foreground of every B-scan j — v > level[j] outside artefact rows, then the 3×3
/// median and the 3×3 Gaussian > 127 — as 64-bit words along depth: bit b of word w of A-scan
/// (i, j) is the sample k = 64·w + b (bits at k ≥ Nz are 0). Words are computed on first use and
/// kept (in a Workspace that outlives it). Calls for different B-scans may run on different threads at once; calls for
/// one B-scan may not. The volume and the scan must outlive it.
class LazyForeground {
  struct FreeDeleter {
    void operator()(void* p) const { std::free(p); }
  };
  template <typename T>
  using Buffer = std::unique_ptr<T[], FreeDeleter>;

 public:
  /// The words and flags, kept between volumes: first use of fresh memory costs a page fault
  /// per 4 KiB (≈ 12 µs each on a virtual machine; 75 ms for a full-size volume's 24 MiB),
  /// far more than the work itself. Grows as needed; never shrinks.
  class Workspace {
   private:
    friend class LazyForeground;
    std::size_t capacity = 0, a_scan_capacity = 0;
    // Indexed by LazyForeground::Index: the words of neighbouring A-scans at one depth share a
    // cache line, as the 3×3 filters read them.
    Buffer<std::uint64_t> raw, median, filtered;
    Buffer<std::uint8_t> state;      // which of the three words are set
    Buffer<std::int16_t> first_raw;  // per A-scan: 0 = unknown, else first raw sample + 1
  };

  /// `level[j]`: the integer threshold of B-scan j (cv::threshold compares v > ⌊T_j⌋). Throws
  /// std::invalid_argument when the volume is not uint8, has fewer than 2 A-scans per B-scan or
  /// samples per A-scan, or when `scan` or `level` do not match it.
  LazyForeground(const Volume& volume, const VolumeScan& scan, std::vector<int> level, Workspace* workspace);

  int words() const { return words_; }
  /// Sets B-scan j's level; only before any word of B-scan j is computed.
  void SetLevel(int j, int level) { level_[static_cast<std::size_t>(j)] = level; }
  /// The thresholded (unfiltered) word; bits at k ≥ Nz repeat the sample Nz − 1.
  std::uint64_t Raw(int i, int j, int w) {
    const std::size_t index = Index(i, j, w);
    return (ws_.state[index] & kRawSet) ? ws_.raw[index] : ComputeRaw(i, j, w, index);
  }
  /// The filtered word.
  std::uint64_t Filtered(int i, int j, int w) {
    const std::size_t index = Index(i, j, w);
    return (ws_.state[index] & kFilteredSet) ? ws_.filtered[index] : ComputeFiltered(i, j, w, index);
  }
  bool IsForeground(int i, int j, int k) { return (Filtered(i, j, k / kChunkSamples) >> (k % kChunkSamples)) & 1u; }
  /// Calls fn(k) for every foreground sample k of A-scan (i, j) in [k_begin, k_end), in order.
  template <typename F>
  void ForEachForeground(int i, int j, int k_begin, int k_end, F&& fn) {
    k_begin = std::max(k_begin, 0);
    k_end = std::min(k_end, nz_);
    for (int w = k_begin / kChunkSamples; w * kChunkSamples < k_end; ++w) {
      std::uint64_t bits = Filtered(i, j, w);
      const int base = w * kChunkSamples;
      if (k_begin > base) bits &= ~std::uint64_t{0} << (k_begin - base);
      if (k_end - base < kChunkSamples) bits &= (std::uint64_t{1} << (k_end - base)) - 1;
      for (; bits; bits &= bits - 1) fn(base + __builtin_ctzll(bits));
    }
  }
  /// The first foreground depth sample of A-scan (i, j), or −1.
  int FirstForeground(int i, int j);
  /// The same for every A-scan of B-scan j: top[i] for i in [0, Nx).
  void FirstForegroundOfBScan(int j, int* top);

 private:
  // Word w of A-scan (i, j) in the workspace: A-scans fastest.
  std::size_t Index(int i, int j, int w) const {
    return (static_cast<std::size_t>(j) * static_cast<std::size_t>(words_) + static_cast<std::size_t>(w)) *
               static_cast<std::size_t>(nx_) +
           static_cast<std::size_t>(i);
  }
  // Chunk w of A-scan (i, j) in VolumeScan::chunk_max: chunks fastest.
  std::size_t ChunkIndex(int i, int j, int w) const {
    return (static_cast<std::size_t>(j) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(i)) *
               static_cast<std::size_t>(words_) +
           static_cast<std::size_t>(w);
  }
  std::uint64_t MedianWord(int i, int j, int w) {
    const std::size_t index = Index(i, j, w);
    return (ws_.state[index] & kMedianSet) ? ws_.median[index] : ComputeMedian(i, j, w, index);
  }
  // The words' computations, on first use; `index` = Index(i, j, w).
  std::uint64_t ComputeRaw(int i, int j, int w, std::size_t index);
  std::uint64_t ComputeMedian(int i, int j, int w, std::size_t index);
  std::uint64_t ComputeFiltered(int i, int j, int w, std::size_t index);
  int FirstRaw(int i, int j);                        // first thresholded sample, or Nz
  int FirstForegroundFrom(int i, int j, int start);  // the search from the neighbours' first raw

  // state bits: which words are set; with the median, its value just before and after the word.
  static constexpr std::uint8_t kRawSet = 1, kMedianSet = 2, kFilteredSet = 4, kMedianBefore = 8, kMedianAfter = 16;

  const Volume& volume_;
  const std::uint8_t* data_;
  const VolumeScan& scan_;
  std::vector<int> level_;
  int nx_, ny_, nz_, words_;
  std::vector<std::uint64_t> allowed_;  // per word: 1 where the row is not an artefact row
  Workspace& ws_;
};

}  // namespace octcal
