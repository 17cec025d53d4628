#include "common/detection/foreground.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#if defined(__x86_64__)
#include <immintrin.h>
#endif
#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "common/parallel/parallel_for.h"

namespace octcal {
namespace {

std::size_t ChunkCount(int nz) { return (static_cast<std::size_t>(nz) + kChunkSamples - 1) / kChunkSamples; }

// cv::BORDER_REFLECT_101 (…, 2, 1 | 0, 1, 2, …, n − 1 | n − 2, …).
int Reflect101(int x, int n) {
  if (n == 1) return 0;
  while (x < 0 || x >= n) x = x < 0 ? -x : 2 * n - 2 - x;
  return x;
}

int Clamp(int x, int n) { return std::clamp(x, 0, n - 1); }

// Bit-sliced majority: for each of the 64 lanes, whether at least five of the nine inputs are 1.
// A carry-save adder tree counts the nine bits into c = s1 + 2·s2 + 4·s4 + 8·s8.
std::uint64_t AtLeastFiveOfNine(const std::uint64_t (&a)[9]) {
  auto full_add = [](std::uint64_t x, std::uint64_t y, std::uint64_t z, std::uint64_t* carry) {
    *carry = (x & y) | (z & (x ^ y));
    return x ^ y ^ z;
  };
  std::uint64_t c0, c1, c2, c3;
  const std::uint64_t s0 = full_add(a[0], a[1], a[2], &c0);
  const std::uint64_t s1 = full_add(a[3], a[4], a[5], &c1);
  const std::uint64_t s2 = full_add(a[6], a[7], a[8], &c2);
  const std::uint64_t ones = full_add(s0, s1, s2, &c3);  // weight 1
  std::uint64_t c4;
  const std::uint64_t t = full_add(c0, c1, c2, &c4);  // weight 2; c4 weight 4
  const std::uint64_t twos = t ^ c3, c5 = t & c3;     // c5 weight 4
  const std::uint64_t fours = c4 ^ c5, eights = c4 & c5;
  return eights | (fours & (twos | ones));
}

// The Gaussian's test n ≥ 8 with n = h_top + 2·h_mid + h_bottom and h = left + 2·centre + right
// (0…4) of a median row: bit-sliced additions.
struct Weighted3 {
  std::uint64_t b0, b1, b2;  // h = b0 + 2·b1 + 4·b2
};
Weighted3 RowSum(std::uint64_t left, std::uint64_t centre, std::uint64_t right) {
  const std::uint64_t s = left ^ right, c = left & right;  // left + right = s + 2c
  return {s, c ^ centre, c & centre};
}
std::uint64_t AtLeastEightOfSixteen(const Weighted3& top, const Weighted3& mid, const Weighted3& bottom) {
  auto majority = [](std::uint64_t x, std::uint64_t y, std::uint64_t z) { return (x & y) | (z & (x ^ y)); };
  // a = top + bottom (0…8), 4 bits.
  const std::uint64_t a0 = top.b0 ^ bottom.b0, k0 = top.b0 & bottom.b0;
  const std::uint64_t a1 = top.b1 ^ bottom.b1 ^ k0, k1 = majority(top.b1, bottom.b1, k0);
  const std::uint64_t a2 = top.b2 ^ bottom.b2 ^ k1, a3 = majority(top.b2, bottom.b2, k1);
  // n = a + 2·mid: bits 3 and 4 are what decide n ≥ 8.
  const std::uint64_t d1 = a1 & mid.b0;
  const std::uint64_t d2 = majority(a2, mid.b1, d1);
  const std::uint64_t n3 = a3 ^ mid.b2 ^ d2, n4 = majority(a3, mid.b2, d2);
  (void)a0;  // n's lowest bit cannot reach 8
  return n3 | n4;
}

// Σv and Σv² of n samples added to *sum and *sum_sq; the compiler widens v² to 32 bits lane by
// lane.
void AddSumsPortable(const std::uint8_t* a, std::size_t n, std::uint64_t* sum, std::uint64_t* sum_sq) {
  std::uint32_t s = 0, q = 0;  // n ≤ 16384: Σv² ≤ 1.07·10⁹ fits
  for (std::size_t k = 0; k < n; ++k) {
    s += a[k];
    q += static_cast<std::uint32_t>(a[k]) * a[k];
  }
  *sum += s;
  *sum_sq += q;
}

// Σv and Σv² added to *sum and *sum_sq, counts[k] += (v_k ≥ bright_level) when count_bright
// (8-bit counters: the caller adds them to its totals every 255 A-scans at most), and the largest
// sample of every chunk, for one A-scan: three loops over the same cache-resident kilobyte.
void ScanAScanPortable(const std::uint8_t* a, std::size_t nz, std::size_t chunks, bool count_bright,
                       std::uint8_t bright_level, std::uint8_t* counts, std::uint8_t* chunk_max, std::uint64_t* sum,
                       std::uint64_t* sum_sq) {
  AddSumsPortable(a, nz, sum, sum_sq);
  if (count_bright) {
    for (std::size_t k = 0; k < nz; ++k)
      counts[k] = static_cast<std::uint8_t>(counts[k] + (a[k] >= bright_level ? 1 : 0));
  }
  for (std::size_t c = 0; c < chunks; ++c) {
    const std::size_t end = std::min(nz, (c + 1) * kChunkSamples);
    std::uint8_t largest = 0;
    for (std::size_t k = c * kChunkSamples; k < end; ++k) largest = std::max(largest, a[k]);
    chunk_max[c] = largest;
  }
}

#if defined(__x86_64__) && defined(__GNUC__)
// Σv² of 32 samples in eight 32-bit lanes.
__attribute__((target("avx2"), always_inline)) inline __m256i SquaresAvx2(__m256i v) {
  const __m256i zero = _mm256_setzero_si256();
  const __m256i low = _mm256_unpacklo_epi8(v, zero), high = _mm256_unpackhi_epi8(v, zero);
  return _mm256_add_epi32(_mm256_madd_epi16(low, low), _mm256_madd_epi16(high, high));
}

// counts[n] += (v_n ≥ level) for 32 samples: v ≥ level ⇔ max(v, level) = v, a mask of −1.
__attribute__((target("avx2"), always_inline)) inline void CountBrightAvx2(__m256i v, __m256i level,
                                                                           std::uint8_t* counts) {
  const __m256i bright = _mm256_cmpeq_epi8(_mm256_max_epu8(v, level), v);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(counts),
                      _mm256_sub_epi8(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(counts)), bright));
}

// ScanAScanPortable in one loop over the A-scan, 64 samples (a chunk) at a time: the pass that
// reads the whole volume, so each sample is loaded once (a third of the loads of the loops
// above, which the compiler vectorises separately), summed by AVX2's sum of absolute
// differences and multiply-add, and counted in bytes. The last partial chunk goes the portable
// way.
__attribute__((target("avx2"))) void ScanAScanAvx2(const std::uint8_t* a, std::size_t nz, std::size_t chunks,
                                                   bool count_bright, std::uint8_t bright_level, std::uint8_t* counts,
                                                   std::uint8_t* chunk_max, std::uint64_t* sum, std::uint64_t* sum_sq) {
  const __m256i zero = _mm256_setzero_si256(), level = _mm256_set1_epi8(static_cast<char>(bright_level));
  __m256i s = zero, q = zero;  // q: 32-bit lanes, ≤ 8·255²·(nz / 64) < 2³¹ for nz ≤ 16384
  std::size_t k = 0, c = 0;
  for (; k + kChunkSamples <= nz; k += kChunkSamples, ++c) {
    const __m256i v0 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(a + k));
    const __m256i v1 = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(a + k + 32));
    s = _mm256_add_epi64(s, _mm256_add_epi64(_mm256_sad_epu8(v0, zero), _mm256_sad_epu8(v1, zero)));
    q = _mm256_add_epi32(q, _mm256_add_epi32(SquaresAvx2(v0), SquaresAvx2(v1)));
    if (count_bright) {
      CountBrightAvx2(v0, level, counts + k);
      CountBrightAvx2(v1, level, counts + k + 32);
    }
    const __m256i m32 = _mm256_max_epu8(v0, v1);
    __m128i m = _mm_max_epu8(_mm256_castsi256_si128(m32), _mm256_extracti128_si256(m32, 1));
    m = _mm_max_epu8(m, _mm_srli_si128(m, 8));
    m = _mm_max_epu8(m, _mm_srli_si128(m, 4));
    m = _mm_max_epu8(m, _mm_srli_si128(m, 2));
    m = _mm_max_epu8(m, _mm_srli_si128(m, 1));
    chunk_max[c] = static_cast<std::uint8_t>(_mm_cvtsi128_si32(m));
  }
  alignas(32) std::uint64_t s4[4];
  alignas(32) std::uint32_t q8[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(s4), s);
  _mm256_store_si256(reinterpret_cast<__m256i*>(q8), q);
  *sum += s4[0] + s4[1] + s4[2] + s4[3];
  for (std::uint32_t lane : q8) *sum_sq += lane;
  if (k < nz)
    ScanAScanPortable(a + k, nz - k, chunks - c, count_bright, bright_level, counts + k, chunk_max + c, sum, sum_sq);
}

void ScanAScan(const std::uint8_t* a, std::size_t nz, std::size_t chunks, bool count_bright, std::uint8_t bright_level,
               std::uint8_t* counts, std::uint8_t* chunk_max, std::uint64_t* sum, std::uint64_t* sum_sq) {
  static const bool avx2 = __builtin_cpu_supports("avx2");
  if (avx2)
    ScanAScanAvx2(a, nz, chunks, count_bright, bright_level, counts, chunk_max, sum, sum_sq);
  else
    ScanAScanPortable(a, nz, chunks, count_bright, bright_level, counts, chunk_max, sum, sum_sq);
}
#else
void ScanAScan(const std::uint8_t* a, std::size_t nz, std::size_t chunks, bool count_bright, std::uint8_t bright_level,
               std::uint8_t* counts, std::uint8_t* chunk_max, std::uint64_t* sum, std::uint64_t* sum_sq) {
  ScanAScanPortable(a, nz, chunks, count_bright, bright_level, counts, chunk_max, sum, sum_sq);
}
#endif

}  // namespace

// Per A-scan, ScanAScan: Σv and Σv² for the B-scan, the bright count per depth row, the largest
// sample per chunk. The artefact rows are only known once every A-scan has been counted, so the
// B-scans' sums are taken over all rows, the expected rows' share is subtracted while each B-scan
// is in cache, and when the rows turn out different the sums are corrected afterwards.
VolumeScan ScanVolume(const Volume& volume, double artifact_fraction, double artifact_level, int threads) {
  VolumeScan scan;
  ScanVolume(volume, artifact_fraction, artifact_level, threads, &scan);
  return scan;
}

void ScanVolume(const Volume& volume, double artifact_fraction, double artifact_level, int threads, VolumeScan* out) {
  ScanVolume(volume, artifact_fraction, artifact_level, threads, out,
             std::vector<bool>(static_cast<std::size_t>(volume.geometry().nz), false), nullptr);
}

void BScanMeanStd(std::uint64_t sum, std::uint64_t sum_sq, std::size_t samples, double* mean, double* stddev) {
  // As cv::meanStdDev: mean = Σv·(1/N), std = √max(Σv²·(1/N) − mean², 0).
  const double scale = 1.0 / static_cast<double>(samples);
  *mean = static_cast<double>(sum) * scale;
  *stddev = std::sqrt(std::max(static_cast<double>(sum_sq) * scale - *mean * *mean, 0.0));
}

void ShapeScan(const VolumeGeometry& g, VolumeScan* scan) {
  scan->chunks = static_cast<int>(ChunkCount(g.nz));
  scan->chunk_max.resize(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny) *
                         static_cast<std::size_t>(scan->chunks));
  scan->mean.resize(static_cast<std::size_t>(g.ny));
  scan->stddev.resize(static_cast<std::size_t>(g.ny));
}

namespace {

std::vector<std::size_t> RowList(const std::vector<bool>& rows) {
  std::vector<std::size_t> list;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    if (rows[k]) list.push_back(k);
  }
  return list;
}

// The share of the listed rows taken out of B-scan j's Σv and Σv² (one strided read of them).
void SubtractRows(const std::uint8_t* bscan, std::size_t nx, std::size_t nz, const std::vector<std::size_t>& rows,
                  std::uint64_t* sum, std::uint64_t* sum_sq) {
  for (std::size_t i = 0; i < nx && !rows.empty(); ++i) {
    const std::uint8_t* a = bscan + i * nz;
    for (std::size_t k : rows) {
      *sum -= a[k];
      *sum_sq -= static_cast<std::uint64_t>(a[k]) * a[k];
    }
  }
}

}  // namespace

bool ScanVolume(const Volume& volume, double artifact_fraction, double artifact_level, int threads, VolumeScan* out,
                const std::vector<bool>& expected_rows, const BScanScanned& after_bscan) {
  if (volume.type() != VoxelType::kUint8) {
    throw std::invalid_argument("ScanVolume: volume is " + ToString(volume.type()) + ", not uint8");
  }
  const VolumeGeometry& g = volume.geometry();
  const std::size_t nx = static_cast<std::size_t>(g.nx), ny = static_cast<std::size_t>(g.ny),
                    nz = static_cast<std::size_t>(g.nz);
  if (expected_rows.size() != nz) {
    throw std::invalid_argument("ScanVolume: " + std::to_string(expected_rows.size()) +
                                " expected artefact-row flags for " + std::to_string(nz) + " depth samples");
  }
  VolumeScan& scan = *out;
  ShapeScan(g, &scan);
  const std::size_t chunks = static_cast<std::size_t>(scan.chunks);
  const std::vector<std::size_t> expected = RowList(expected_rows);
  std::vector<std::uint64_t> sum(ny), sum_sq(ny);
  std::vector<std::uint16_t>& bright = scan.bright;  // per B-scan and row; Nx ≤ 16384 fits
  bright.assign(ny * nz, 0);
  const double level = std::ceil(artifact_level);
  const bool count_bright = artifact_fraction > 0.0 && level <= 255.0;
  const auto bright_level = static_cast<std::uint8_t>(std::clamp(level, 0.0, 255.0));
  const std::uint8_t* data = volume.data<std::uint8_t>();
  ParallelFor(g.ny, threads, [&](int jj) {
    const std::size_t j = static_cast<std::size_t>(jj);
    const std::uint8_t* bscan = data + j * nx * nz;
    std::uint16_t* rows = bright.data() + j * nz;
    std::vector<std::uint8_t> counts(count_bright ? nz : 0, 0);  // at most 255 A-scans' worth
    std::uint64_t s = 0, q = 0;
    for (std::size_t i = 0; i < nx; ++i) {
      ScanAScan(bscan + i * nz, nz, chunks, count_bright, bright_level, counts.data(),
                scan.chunk_max.data() + (j * nx + i) * chunks, &s, &q);
      if (count_bright && ((i + 1) % 255 == 0 || i + 1 == nx)) {
        for (std::size_t k = 0; k < nz; ++k) rows[k] = static_cast<std::uint16_t>(rows[k] + counts[k]);
        std::fill(counts.begin(), counts.end(), std::uint8_t{0});
      }
    }
    sum[j] = s;
    sum_sq[j] = q;
    SubtractRows(bscan, nx, nz, expected, &s, &q);  // while the B-scan is in cache
    BScanMeanStd(s, q, nx * nz, &scan.mean[j], &scan.stddev[j]);
    if (after_bscan) after_bscan(jj, scan.mean[j], scan.stddev[j]);
  });

  scan.artifact_row.assign(nz, false);
  if (count_bright) {
    std::vector<bool> core(nz, false);
    for (std::size_t k = 0; k < nz; ++k) {
      std::uint64_t total = 0;
      for (std::size_t j = 0; j < ny; ++j) total += bright[j * nz + k];
      core[k] = static_cast<double>(total) > artifact_fraction * static_cast<double>(nx * ny);
    }
    for (std::size_t k = 0; k < nz; ++k) {
      if (!core[k]) continue;
      for (std::size_t kk = k >= 2 ? k - 2 : 0; kk <= std::min(nz - 1, k + 2); ++kk) scan.artifact_row[kk] = true;
    }
  }
  if (scan.artifact_row == expected_rows) return true;
  const std::vector<std::size_t> artifact_rows = RowList(scan.artifact_row);
  ParallelFor(g.ny, threads, [&](int jj) {
    const std::size_t j = static_cast<std::size_t>(jj);
    std::uint64_t s = sum[j], q = sum_sq[j];
    SubtractRows(data + j * nx * nz, nx, nz, artifact_rows, &s, &q);
    BScanMeanStd(s, q, nx * nz, &scan.mean[j], &scan.stddev[j]);
  });
  return false;
}

namespace {

// Zeroed or not, memory of `count` T; on Linux in 2 MiB pages where the kernel allows them (a
// few faults instead of thousands, and fewer TLB misses on the random-access words).
template <typename T>
T* AllocatePages(std::size_t count) {
  constexpr std::size_t kHugePage = std::size_t{2} << 20;
  const std::size_t bytes = (count * sizeof(T) + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, bytes);
  if (!p) throw std::bad_alloc();
#if defined(MADV_HUGEPAGE)
  madvise(p, bytes, MADV_HUGEPAGE);
#endif
  return static_cast<T*>(p);
}

}  // namespace

LazyForeground::LazyForeground(const Volume& volume, const VolumeScan& scan, std::vector<int> level,
                               Workspace* workspace)
    : volume_(volume), scan_(scan), level_(std::move(level)), ws_(*workspace) {
  const VolumeGeometry& g = volume.geometry();
  nx_ = g.nx;
  ny_ = g.ny;
  nz_ = g.nz;
  words_ = static_cast<int>(ChunkCount(nz_));
  if (volume.type() != VoxelType::kUint8) throw std::invalid_argument("LazyForeground: volume is not uint8");
  data_ = volume.data<std::uint8_t>();
  if (nx_ < 2 || nz_ < 2)
    throw std::invalid_argument("LazyForeground: a 3×3 filter needs at least 2 A-scans and 2 samples");
  if (static_cast<int>(level_.size()) != ny_ || scan.chunks != words_ ||
      scan.chunk_max.size() !=
          static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_) * static_cast<std::size_t>(words_) ||
      static_cast<int>(scan.artifact_row.size()) != nz_) {
    throw std::invalid_argument("LazyForeground: the scan or the levels do not belong to this volume");
  }
  allowed_.assign(static_cast<std::size_t>(words_), 0);
  for (int k = 0; k < nz_; ++k) {
    if (!scan.artifact_row[static_cast<std::size_t>(k)])
      allowed_[static_cast<std::size_t>(k / kChunkSamples)] |= std::uint64_t{1} << (k % kChunkSamples);
  }
  const std::size_t a_scans = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);
  const std::size_t n = a_scans * static_cast<std::size_t>(words_);
  if (ws_.capacity < n) {
    ws_.raw.reset(AllocatePages<std::uint64_t>(n));
    ws_.median.reset(AllocatePages<std::uint64_t>(n));
    ws_.filtered.reset(AllocatePages<std::uint64_t>(n));
    ws_.state.reset(AllocatePages<std::uint8_t>(n));
    ws_.capacity = n;
  }
  if (ws_.a_scan_capacity < a_scans) {
    ws_.first_raw.reset(AllocatePages<std::int16_t>(a_scans));
    ws_.a_scan_capacity = a_scans;
  }
  std::fill(ws_.state.get(), ws_.state.get() + n, std::uint8_t{0});
  std::fill(ws_.first_raw.get(), ws_.first_raw.get() + a_scans, std::int16_t{0});
}

std::uint64_t LazyForeground::ComputeRaw(int i, int j, int w, std::size_t index) {
  const int level = level_[static_cast<std::size_t>(j)];
  const int begin = w * kChunkSamples, count = std::min(kChunkSamples, nz_ - begin);
  std::uint64_t bits = 0;
  if (level < 255 && scan_.chunk_max[ChunkIndex(i, j, w)] > level) {
    const std::uint8_t* p = data_ + volume_.Offset(i, j, begin);
#if defined(__SSE2__)
    if (count == kChunkSamples) {
      // Unsigned v > level as a signed compare of both shifted by 128; one mask bit per byte.
      const __m128i bias = _mm_set1_epi8(static_cast<char>(0x80));
      const __m128i threshold = _mm_set1_epi8(static_cast<char>(level ^ 0x80));
      for (int q = 0; q < 4; ++q) {
        const __m128i v = _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 16 * q)), bias);
        const auto mask = static_cast<std::uint16_t>(_mm_movemask_epi8(_mm_cmpgt_epi8(v, threshold)));
        bits |= static_cast<std::uint64_t>(mask) << (16 * q);
      }
    } else
#endif
    {
      for (int b = 0; b < count; ++b) bits |= static_cast<std::uint64_t>(p[b] > level) << b;
    }
    bits &= allowed_[static_cast<std::size_t>(w)];
  }
  if (count < kChunkSamples && ((bits >> (count - 1)) & 1u)) bits |= ~std::uint64_t{0} << count;
  ws_.raw[index] = bits;
  ws_.state[index] |= kRawSet;
  return bits;
}

// The median of rows i − 1, i, i + 1 (replicated at the B-scan's edges) at k − 1, k, k + 1.
// Also the median just outside the word on either side, M(64w − 1) and M(64w + 64), from the
// same nine raw words: the Gaussian of this word needs them, and would otherwise compute the
// two neighbouring median words for one bit each.
std::uint64_t LazyForeground::ComputeMedian(int i, int j, int w, std::size_t index) {
  std::uint64_t in[9];
  int count_before = 0, count_after = 0;
  for (int r = 0; r < 3; ++r) {
    const int q = Clamp(i - 1 + r, nx_);
    const std::uint64_t c = Raw(q, j, w);
    const std::uint64_t previous = w > 0 ? Raw(q, j, w - 1) : 0, next = w + 1 < words_ ? Raw(q, j, w + 1) : 0;
    const std::uint64_t before = w > 0 ? previous >> 63 : (c & 1u);
    const std::uint64_t after = w + 1 < words_ ? next << 63 : (c & (std::uint64_t{1} << 63));
    in[3 * r] = (c << 1) | before;
    in[3 * r + 1] = c;
    in[3 * r + 2] = (c >> 1) | after;
    count_before += static_cast<int>(((previous >> 62) & 1u) + (previous >> 63) + (c & 1u));
    count_after += static_cast<int>((c >> 63) + (next & 1u) + ((next >> 1) & 1u));
  }
  const std::uint64_t m = AtLeastFiveOfNine(in);
  ws_.median[index] = m;
  ws_.state[index] |= static_cast<std::uint8_t>(kMedianSet | (w > 0 && count_before >= 5 ? kMedianBefore : 0) |
                                                (w + 1 < words_ && count_after >= 5 ? kMedianAfter : 0));
  return m;
}

// The Gaussian of median rows i − 1, i, i + 1 (reflected at the edges, as both axes are).
std::uint64_t LazyForeground::ComputeFiltered(int i, int j, int w, std::size_t index) {
  const int last = nz_ - 1 - w * kChunkSamples;  // bit of k = Nz − 1 when < 64
  Weighted3 rows[3];
  for (int r = 0; r < 3; ++r) {
    const int q = Reflect101(i - 1 + r, nx_);
    const std::uint64_t c = MedianWord(q, j, w);
    const std::uint8_t edges = ws_.state[Index(q, j, w)];
    // M(−1) = M(1) at the top; M(Nz) = M(Nz − 2) at the bottom.
    const std::uint64_t before = w > 0 ? (edges & kMedianBefore ? 1u : 0u) : (c >> 1) & 1u;
    const std::uint64_t after = w + 1 < words_ && (edges & kMedianAfter) ? std::uint64_t{1} << 63 : 0;
    std::uint64_t left = (c << 1) | before, right = (c >> 1) | after;
    if (last < kChunkSamples) {
      const std::uint64_t below_last = last >= 1 ? (c >> (last - 1)) & 1u : before;
      right = (right & ~(std::uint64_t{1} << last)) | (below_last << last);
    }
    rows[r] = RowSum(left, c, right);
  }
  std::uint64_t f = AtLeastEightOfSixteen(rows[0], rows[1], rows[2]);
  if (last < kChunkSamples - 1) f &= (std::uint64_t{1} << (last + 1)) - 1;
  ws_.filtered[index] = f;
  ws_.state[index] |= kFilteredSet;
  return f;
}

int LazyForeground::FirstRaw(int i, int j) {
  std::int16_t& cached =
      ws_.first_raw[static_cast<std::size_t>(j) * static_cast<std::size_t>(nx_) + static_cast<std::size_t>(i)];
  if (cached > 0) return cached - 1;
  int first = nz_;
  const int level = level_[static_cast<std::size_t>(j)];
  const std::uint8_t* chunk_max = scan_.chunk_max.data() + ChunkIndex(i, j, 0);
  for (int w = 0; w < words_ && first == nz_; ++w) {
    if (chunk_max[w] <= level) continue;
    const std::uint64_t bits = Raw(i, j, w);
    if (bits) first = std::min(nz_, w * kChunkSamples + __builtin_ctzll(bits));
  }
  cached = static_cast<std::int16_t>(first + 1);
  return first;
}

// The filtered sample k can be 1 only if a thresholded one lies within two rows and two
// samples of it, so the search starts two samples above the first thresholded sample of the
// five A-scans around.
int LazyForeground::FirstForeground(int i, int j) {
  int start = nz_;
  for (int q = std::max(0, i - 2); q <= std::min(nx_ - 1, i + 2); ++q) start = std::min(start, FirstRaw(q, j));
  return FirstForegroundFrom(i, j, start);
}

int LazyForeground::FirstForegroundFrom(int i, int j, int start) {
  if (start == nz_) return -1;
  for (int w = std::max(0, start - 2) / kChunkSamples; w < words_; ++w) {
    const std::uint64_t f = Filtered(i, j, w);
    if (f) return w * kChunkSamples + __builtin_ctzll(f);
  }
  return -1;
}

// FirstForeground along the B-scan, each A-scan's first thresholded sample found once.
void LazyForeground::FirstForegroundOfBScan(int j, int* top) {
  std::vector<int> first(static_cast<std::size_t>(nx_));
  for (int i = 0; i < nx_; ++i) first[static_cast<std::size_t>(i)] = FirstRaw(i, j);
  for (int i = 0; i < nx_; ++i) {
    int start = nz_;
    for (int q = std::max(0, i - 2); q <= std::min(nx_ - 1, i + 2); ++q)
      start = std::min(start, first[static_cast<std::size_t>(q)]);
    top[i] = FirstForegroundFrom(i, j, start);
  }
}

}  // namespace octcal
