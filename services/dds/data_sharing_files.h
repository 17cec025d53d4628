#pragma once

/// @file
/// Data-sharing files of killed processes, removed by the next octcal service that starts.
///
/// Fast DDS 2.9 makes a file in /dev/shm for every data-sharing endpoint — a writer's pool of
/// samples, a reader's notification segment — named `fast_datasharing_<GUID prefix>_<entity>`,
/// and removes it when the endpoint is deleted. A process killed before that leaves it behind for
/// good, and a volume writer's pool holds its volumes' pages (hundreds of MiB of RAM on a
/// tmpfs). Fast DDS reclaims its transport segments through lock files, but has nothing of the
/// kind for these, so octcal adds it: a process holds a shared flock(2) on a marker
/// `<file>.octcal-owner` for each of its data-sharing endpoints, and a marker that no process
/// holds names a dead owner's file. flock works between processes and between pid namespaces
/// that share /dev/shm (containers with --ipc=host); files without a marker (other programs')
/// are never touched.

#include <filesystem>
#include <string>

#include <fastdds/rtps/common/Guid.h>

namespace octcal::dds {

/// The file Fast DDS 2.9 keeps in `dir` for the data-sharing endpoint `guid`.
std::filesystem::path DataSharingFile(const eprosima::fastrtps::rtps::GUID_t& guid,
                                      const std::filesystem::path& dir = "/dev/shm");

/// Holds the marker of one data-sharing file while the endpoint lives; nothing when the endpoint
/// has no such file (data sharing off). Never throws: a marker that cannot be made is logged.
class DataSharingFileOwner {
 public:
  explicit DataSharingFileOwner(const std::filesystem::path& file);
  ~DataSharingFileOwner();  ///< Removes the marker (Fast DDS removes the file itself).
  DataSharingFileOwner(const DataSharingFileOwner&) = delete;
  DataSharingFileOwner& operator=(const DataSharingFileOwner&) = delete;
  bool owns() const { return fd_ >= 0; }

 private:
  std::filesystem::path marker_;
  int fd_ = -1;
};

/// Removes, in `dir`, every data-sharing file whose marker no process holds, and the marker.
/// Returns the files removed.
int RemoveDeadDataSharingFiles(const std::filesystem::path& dir = "/dev/shm");

}  // namespace octcal::dds
