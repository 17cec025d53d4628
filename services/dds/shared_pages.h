#pragma once

/// @file
/// This process's view of memory that another process writes: on one host, the DDS writer's
/// pool that Fast DDS's data sharing maps into a reader. Which mapping holds an address, how
/// much of it is resident, and giving back the pages of a range once it has been read.
///
/// A reader that reads every slot of a writer's pool in turn ends up with the whole pool in its
/// resident set (the tip detection: four 64 MiB volumes), although the pages are the writer's:
/// they stay in the shared file whatever the reader does. madvise(MADV_DONTNEED) on a MAP_SHARED
/// mapping drops only this process's page-table entries, and the next read maps the same pages
/// again. What that costs depends on the host. Where the file is backed by huge pages (a tmpfs
/// mounted with `huge=within_size`, see deploy/tune-host.sh) it is 32 faults for 64 MiB: ~0.7 ms
/// more to read a volume on the project's VM. On 4 KiB pages it is 16384 pages mapped again, and
/// on that VM, a PVM guest whose page tables the hypervisor shadows, the first touch of each
/// newly mapped page traps to the hypervisor: ~2.5 µs a page, ~40 ms a volume (prefaulting with
/// MADV_POPULATE_READ does not avoid it). Hence PageRelease::kAuto, which gives pages back on
/// huge pages, and on 4 KiB pages only where it measures mapping them again to be cheap. On
/// private memory MADV_DONTNEED would zero the pages, so nothing here ever releases private
/// memory.

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <tuple>

#include "common/base/enum_names.h"

namespace octcal {

/// One mapping of this process, as /proc/self/maps lists it.
struct MappedRegion {
  std::uintptr_t begin = 0;  ///< Its first byte.
  std::uintptr_t end = 0;    ///< One past its last byte.
  bool shared = false;       ///< MAP_SHARED (an 's' in the permissions).
  std::string device;        ///< The backing file's device, "major:minor" ("00:00" when anonymous).
  std::uint64_t inode = 0;   ///< The backing file's inode (0 when anonymous).
  std::string path;          ///< As /proc/self/maps gives it; empty when anonymous.

  /// Whether [data, data + bytes) lies inside this mapping.
  bool Holds(const void* data, std::size_t bytes) const;
};

/// The mapping that holds `address`, or nullopt when none does. Reads /proc/self/maps (no page
/// walk: cheap enough per volume). Throws std::runtime_error when it cannot be read.
std::optional<MappedRegion> MappingOf(const void* address);

/// This process's second mapping of the same pages as a shared mapping (mremap with an old size
/// of 0), so that what is read through it stays readable after the first is unmapped. Fast DDS
/// unmaps a writer's data-sharing pool as soon as the writer leaves, even while a volume loaned
/// from it is being read: the tip detection died with SIGSEGV when a replay ended (issue #22).
/// Read through the copy, a volume outlives its writer. Pages cost nothing until touched, and
/// stay mapped in the copy from volume to volume (SharedPageReleaser gives them back as in the
/// first). Thread-compatible; the copy is unmapped when this is destroyed.
class SharedMappingCopy {
 public:
  enum class Outcome {
    kCopied,   ///< The range lies in one shared mapping, now copied.
    kPrivate,  ///< The range is in private memory (e.g. a reader's own history): nothing to copy.
    kGone,     ///< No mapping holds the range (unmapped just now, e.g. its writer left): do not read it.
  };
  /// A copy of the shared mapping that holds [data, data + bytes), when the range lies in one;
  /// *outcome says what was found. Never throws (nullptr and kGone when /proc cannot be read).
  static std::unique_ptr<SharedMappingCopy> Of(const void* data, std::size_t bytes, Outcome* outcome);
  ~SharedMappingCopy();
  SharedMappingCopy(const SharedMappingCopy&) = delete;
  SharedMappingCopy& operator=(const SharedMappingCopy&) = delete;

  /// Whether [original, original + bytes) lies in the mapping that was copied (its addresses
  /// then, which Fast DDS may have unmapped since).
  bool Holds(const void* original, std::size_t bytes) const { return original_.Holds(original, bytes); }
  /// The copy's address of the byte at `original` (which Holds).
  const std::uint8_t* Translate(const void* original) const {
    return copy_ + (reinterpret_cast<std::uintptr_t>(original) - original_.begin);
  }

 private:
  SharedMappingCopy(const MappedRegion& original, std::uint8_t* copy) : original_(original), copy_(copy) {}
  MappedRegion original_;
  std::uint8_t* copy_;
};

/// How much of a mapping is resident in this process.
struct Residency {
  std::size_t resident_bytes = 0;   ///< Its Rss.
  std::size_t huge_page_bytes = 0;  ///< Of which mapped by huge pages (ShmemPmdMapped + FilePmdMapped).
};
/// From /proc/self/smaps, which makes the kernel walk the page tables of every mapping up to
/// this one (milliseconds in a service: once per mapping, not per volume). Throws
/// std::runtime_error when the mapping is not listed there or smaps cannot be read.
Residency ResidencyOf(const MappedRegion& region);

/// Whether a reader gives back its mapping of a shared volume's pages after reading it.
enum class PageRelease {
  kAuto,    ///< When mapping the pages again is cheap: huge pages, or 4 KiB ones measured cheap.
  kAlways,  ///< Whenever the volume is in shared memory (the least resident memory).
  kNever,   ///< Keep every page mapped (the fastest re-read on 4 KiB pages).
};
/// "auto", "always" or "never"; throws std::invalid_argument naming any other value.
inline constexpr EnumNames<PageRelease, 3> kPageReleaseNames{
    {{PageRelease::kAuto, "auto"}, {PageRelease::kAlways, "always"}, {PageRelease::kNever, "never"}}};
inline std::string ToString(PageRelease policy) { return NameOf(kPageReleaseNames, policy); }

/// Gives back this process's mapping of ranges of shared memory once they have been read (see
/// the file comment). Thread-safe.
class SharedPageReleaser {
 public:
  /// What auto allows mapping a given-back 4 KiB page again to cost: 250 ns, ~4 ms a 64 MiB
  /// volume, a sixth of the tip detection's time for one.
  static constexpr double kDefaultRemapBudgetNsPerPage = 250.0;

  /// `remap_budget_ns_per_page` matters only to kAuto on 4 KiB pages: each such mapping is
  /// measured once, when it first has pages mapped in (up to 512 of the range's pages given
  /// back and read again, twice, the faster taken), and its volumes' pages are given back when
  /// that costs at most this a page.
  explicit SharedPageReleaser(PageRelease policy, double remap_budget_ns_per_page = kDefaultRemapBudgetNsPerPage)
      : policy_(policy), remap_budget_ns_per_page_(remap_budget_ns_per_page) {}

  /// Releases every page that [data, data + bytes) touches, whole, when the range lies in one
  /// shared mapping and the policy allows it; huge-page mappings are released in whole huge
  /// pages. Returns the bytes released: 0 for private memory, for a range that crosses
  /// mappings, and when /proc cannot be read (it never throws: readers call it while returning
  /// a loan).
  std::size_t Release(const void* data, std::size_t bytes);

 private:
  using MappingKey = std::tuple<std::uintptr_t, std::uintptr_t, std::string, std::uint64_t>;

  struct Judgement {
    bool huge_pages = false;  ///< Its pages are mapped by huge pages.
    bool give_back = false;   ///< The policy gives its volumes' pages back.
  };

  const PageRelease policy_;
  const double remap_budget_ns_per_page_;
  std::mutex mutex_;
  std::map<MappingKey, Judgement> judgements_;  ///< Per mapping, judged once it has pages mapped in.
};

}  // namespace octcal
