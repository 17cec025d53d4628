#include "services/support/shared_pages.h"

#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <spdlog/spdlog.h>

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

PageRelease ParsePageRelease(const std::string& name) {
  if (name == "auto") return PageRelease::kAuto;
  if (name == "always") return PageRelease::kAlways;
  if (name == "never") return PageRelease::kNever;
  throw std::invalid_argument("page release \"" + name + "\" is none of auto, always, never");
}

std::string ToString(PageRelease policy) {
  switch (policy) {
    case PageRelease::kAuto: return "auto";
    case PageRelease::kAlways: return "always";
    case PageRelease::kNever: return "never";
  }
  return "?";
}

std::size_t SharedPageReleaser::Release(const void* data, std::size_t bytes) {
  if (policy_ == PageRelease::kNever || data == nullptr || bytes == 0) return 0;
  const auto p = reinterpret_cast<std::uintptr_t>(data);
  if (policy_ == PageRelease::kAuto) {
    // A range in a mapping already judged to have 4 KiB pages is kept without reading /proc
    // again (the untuned host's every volume). Keeping is safe whatever is mapped there now;
    // giving back is not, so a release always reads the mapping afresh below.
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [key, huge] : holds_huge_pages_) {
      if (!huge && p >= std::get<0>(key) && p < std::get<1>(key)) return 0;
    }
  }
  try {
    const std::optional<MappedRegion> region = MappingOf(data);
    if (!region || !region->shared || !region->Holds(data, bytes)) return 0;
    bool huge = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      const MappingKey key{region->begin, region->end, region->device, region->inode};
      auto it = holds_huge_pages_.find(key);
      if (it == holds_huge_pages_.end()) {
        // Judged from pages mapped in; with none yet (a volume that was not read) nothing is
        // there to give back, and the next volume judges.
        const Residency residency = ResidencyOf(*region);
        if (residency.resident_bytes == 0) return 0;
        it = holds_huge_pages_.emplace(key, residency.huge_page_bytes > 0).first;
        const bool released = it->second || policy_ == PageRelease::kAlways;
        spdlog::info("{} ({} MiB, {} pages): its volumes' pages are {} after each read (page release {})",
                     region->path.empty() ? "a shared mapping" : region->path, (region->end - region->begin) >> 20,
                     it->second ? "huge" : "4 KiB", released ? "given back" : "kept mapped", ToString(policy_));
      }
      huge = it->second;
    }
    if (policy_ == PageRelease::kAuto && !huge) return 0;
    // Every page the range touches, whole: a shared page given back loses nothing (the pages
    // at the ends may hold other samples' bytes, which the next read maps again), and a huge
    // page cut in two would be mapped again 4 KiB at a time.
    const std::uintptr_t granule = huge ? HugePageBytes() : PageBytes();
    const std::uintptr_t first = std::max(p / granule * granule, region->begin);
    const std::uintptr_t last = std::min((p + bytes + granule - 1) / granule * granule, region->end);
    if (madvise(reinterpret_cast<void*>(first), last - first, MADV_DONTNEED) != 0) return 0;
    return last - first;
  } catch (const std::exception& e) {
    spdlog::warn("shared pages not given back: {}", e.what());
    return 0;
  }
}

}  // namespace octcal
