#include "services/dds/shared_pages.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <spdlog/fmt/fmt.h>
#include <spdlog/spdlog.h>

#include "services/dds/log.h"

namespace octcal {
namespace {

// One line of /proc/self/maps: "begin-end perms offset major:minor inode [path]".
std::optional<MappedRegion> ParseMapsLine(const std::string& line) {
  std::istringstream in(line);
  MappedRegion r;
  std::string range, perms, offset;
  if (!(in >> range >> perms >> offset >> r.device >> r.inode)) return std::nullopt;
  unsigned long long begin = 0, end = 0;
  if (std::sscanf(range.c_str(), "%llx-%llx", &begin, &end) != 2 || perms.size() < 4) return std::nullopt;
  r.begin = static_cast<std::uintptr_t>(begin);
  r.end = static_cast<std::uintptr_t>(end);
  r.shared = perms[3] == 's';
  std::getline(in >> std::ws, r.path);
  return r;
}

std::size_t PageBytes() { return static_cast<std::size_t>(sysconf(_SC_PAGESIZE)); }

// The kernel's transparent huge page (PMD) size; 2 MiB where it does not say.
std::size_t HugePageBytes() {
  static const std::size_t bytes = [] {
    std::ifstream in("/sys/kernel/mm/transparent_hugepage/hpage_pmd_size");
    std::size_t b = 0;
    return (in >> b) && b > 0 ? b : std::size_t{2} << 20;
  }();
  return bytes;
}

// Nanoseconds a page to map the pages of [first, last) (page-aligned, resident, at most 512 of
// them used) again once given back: each is given back and one byte of it read, twice, and the
// faster pass counts (a preempted pass only overstates). Infinity when it cannot be measured.
double RemapNsPerPage(std::uintptr_t first, std::uintptr_t last) {
  const std::size_t page = PageBytes();
  const std::size_t pages = std::min<std::size_t>((last - first) / page, 512);
  if (pages == 0) return std::numeric_limits<double>::infinity();
  double best_ns = std::numeric_limits<double>::infinity();
  for (int pass = 0; pass < 2; ++pass) {
    if (madvise(reinterpret_cast<void*>(first), pages * page, MADV_DONTNEED) != 0) break;
    const auto* bytes = reinterpret_cast<const volatile std::uint8_t*>(first);
    const auto start = std::chrono::steady_clock::now();
    for (std::size_t n = 0; n < pages; ++n) static_cast<void>(bytes[n * page]);
    const std::chrono::duration<double, std::nano> took = std::chrono::steady_clock::now() - start;
    best_ns = std::min(best_ns, took.count() / static_cast<double>(pages));
  }
  return best_ns;
}

}  // namespace

bool MappedRegion::Holds(const void* data, std::size_t bytes) const {
  const auto p = reinterpret_cast<std::uintptr_t>(data);
  return p >= begin && p < end && bytes <= end - p;
}

std::optional<MappedRegion> MappingOf(const void* address) {
  std::ifstream maps("/proc/self/maps");
  if (!maps) throw std::runtime_error("cannot read /proc/self/maps");
  const auto p = reinterpret_cast<std::uintptr_t>(address);
  for (std::string line; std::getline(maps, line);) {
    // The range first: a service has hundreds of mappings, and only one line is wanted.
    char* dash = nullptr;
    const unsigned long long begin = std::strtoull(line.c_str(), &dash, 16);
    if (*dash != '-' || p < begin || p >= std::strtoull(dash + 1, nullptr, 16)) continue;
    return ParseMapsLine(line);
  }
  return std::nullopt;
}

std::unique_ptr<SharedMappingCopy> SharedMappingCopy::Of(const void* data, std::size_t bytes, Outcome* outcome) {
  *outcome = Outcome::kGone;
  std::optional<MappedRegion> region;
  try {
    region = MappingOf(data);
  } catch (const std::runtime_error&) {
    return nullptr;
  }
  if (!region || !region->Holds(data, bytes)) return nullptr;
  if (!region->shared) {
    *outcome = Outcome::kPrivate;
    return nullptr;
  }
  // An old size of 0 maps the same pages of a shared mapping again, at an address of the
  // kernel's choosing. It fails (EFAULT, EINVAL) if Fast DDS unmapped the region meanwhile.
  void* copy = mremap(reinterpret_cast<void*>(region->begin), 0, region->end - region->begin, MREMAP_MAYMOVE);
  if (copy == MAP_FAILED) return nullptr;
  *outcome = Outcome::kCopied;
  return std::unique_ptr<SharedMappingCopy>(new SharedMappingCopy(*region, static_cast<std::uint8_t*>(copy)));
}

SharedMappingCopy::~SharedMappingCopy() { munmap(copy_, original_.end - original_.begin); }

Residency ResidencyOf(const MappedRegion& region) {
  std::ifstream smaps("/proc/self/smaps");
  if (!smaps) throw std::runtime_error("cannot read /proc/self/smaps");
  bool inside = false, found = false;
  Residency out;
  for (std::string line; std::getline(smaps, line);) {
    // A mapping's header line starts with its range; its fields are "Name:  value kB".
    const std::size_t colon = line.find(':');
    const std::size_t space = line.find(' ');
    if (colon == std::string::npos || (space != std::string::npos && space < colon)) {
      if (inside) break;
      const std::optional<MappedRegion> r = ParseMapsLine(line);
      inside = r && r->begin == region.begin && r->end == region.end;
      found = found || inside;
      continue;
    }
    if (!inside) continue;
    const std::string name = line.substr(0, colon);
    const std::size_t kib = std::strtoull(line.c_str() + colon + 1, nullptr, 10);
    if (name == "Rss") out.resident_bytes = kib << 10;
    if (name == "ShmemPmdMapped" || name == "FilePmdMapped") out.huge_page_bytes += kib << 10;
  }
  if (!found) throw std::runtime_error("/proc/self/smaps does not list the mapping " + region.path);
  return out;
}

std::size_t SharedPageReleaser::Release(const void* data, std::size_t bytes) {
  if (policy_ == PageRelease::kNever || data == nullptr || bytes == 0) return 0;
  const auto p = reinterpret_cast<std::uintptr_t>(data);
  if (policy_ == PageRelease::kAuto) {
    // A range in a mapping already judged to keep its pages is kept without reading /proc
    // again (the untuned VM's every volume). Keeping is safe whatever is mapped there now;
    // giving back is not, so a release always reads the mapping afresh below.
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [key, judgement] : judgements_) {
      if (!judgement.give_back && p >= std::get<0>(key) && p < std::get<1>(key)) return 0;
    }
  }
  try {
    const std::optional<MappedRegion> region = MappingOf(data);
    if (!region || !region->shared || !region->Holds(data, bytes)) return 0;
    Judgement judgement;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const MappingKey key{region->begin, region->end, region->device, region->inode};
      auto it = judgements_.find(key);
      if (it == judgements_.end()) {
        // Judged from pages mapped in; with none yet (a volume that was not read) nothing is
        // there to give back, and the next volume judges.
        const Residency residency = ResidencyOf(*region);
        if (residency.resident_bytes == 0) return 0;
        Judgement j;
        j.huge_pages = residency.huge_page_bytes > 0;
        std::string cost;
        if (policy_ == PageRelease::kAlways || j.huge_pages) {
          j.give_back = true;
        } else {
          // Only the range's whole pages inside it are measured: they have just been read.
          const std::uintptr_t page = PageBytes();
          const double ns = RemapNsPerPage((p + page - 1) / page * page, (p + bytes) / page * page);
          j.give_back = ns <= remap_budget_ns_per_page_;
          cost =
              fmt::format(", {:.0f} ns a page to map again against a budget of {:.0f}", ns, remap_budget_ns_per_page_);
        }
        it = judgements_.emplace(key, j).first;
        dds::Log().info("{} ({} MiB, {} pages{}): its volumes' pages are {} after each read (page release {})",
                   region->path.empty() ? "a shared mapping" : region->path, (region->end - region->begin) >> 20,
                   j.huge_pages ? "huge" : "4 KiB", cost, j.give_back ? "given back" : "kept mapped",
                   ToString(policy_));
      }
      judgement = it->second;
    }
    if (!judgement.give_back) return 0;
    // Every page the range touches, whole: a shared page given back loses nothing (the pages
    // at the ends may hold other samples' bytes, which the next read maps again), and a huge
    // page cut in two would be mapped again 4 KiB at a time.
    const std::uintptr_t granule = judgement.huge_pages ? HugePageBytes() : PageBytes();
    const std::uintptr_t first = std::max(p / granule * granule, region->begin);
    const std::uintptr_t last = std::min((p + bytes + granule - 1) / granule * granule, region->end);
    if (madvise(reinterpret_cast<void*>(first), last - first, MADV_DONTNEED) != 0) return 0;
    return last - first;
  } catch (const std::exception& e) {
    dds::Log().warn("shared pages not given back: {}", e.what());
    return 0;
  }
}

}  // namespace octcal
