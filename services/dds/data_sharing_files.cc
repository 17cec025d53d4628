#include "services/dds/data_sharing_files.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <sstream>
#include <system_error>

#include <spdlog/spdlog.h>

#include "services/dds/log.h"

namespace octcal::dds {
namespace {

constexpr const char* kMarkerSuffix = ".octcal-owner";

}  // namespace

std::filesystem::path DataSharingFile(const eprosima::fastrtps::rtps::GUID_t& guid, const std::filesystem::path& dir) {
  // Fast DDS's own GuidPrefix and EntityId printers make the name (DataSharingPayloadPool).
  std::ostringstream name;
  name << "fast_datasharing_" << guid.guidPrefix << "_" << guid.entityId;
  return dir / name.str();
}

DataSharingFileOwner::DataSharingFileOwner(const std::filesystem::path& file) {
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) return;
  marker_ = file;
  marker_ += kMarkerSuffix;
  // Locked under a temporary name, then renamed into place: a janitor never sees an unlocked
  // marker of a live owner.
  std::filesystem::path staging = marker_;
  staging += ".new";
  fd_ = ::open(staging.c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0644);
  if (fd_ >= 0 && ::flock(fd_, LOCK_SH) == 0 && ::rename(staging.c_str(), marker_.c_str()) == 0) return;
  Log().warn("{}: cannot hold its owner marker ({}); if this process is killed, the file stays", file.string(),
             std::strerror(errno));
  if (fd_ >= 0) ::close(fd_);
  ::unlink(staging.c_str());
  fd_ = -1;
}

DataSharingFileOwner::~DataSharingFileOwner() {
  if (fd_ < 0) return;
  ::unlink(marker_.c_str());
  ::close(fd_);
}

int RemoveDeadDataSharingFiles(const std::filesystem::path& dir) {
  int removed = 0;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = entry.path().filename().string();
    const std::size_t suffix = name.rfind(kMarkerSuffix);
    if (name.rfind("fast_datasharing_", 0) != 0 || suffix == std::string::npos ||
        suffix + std::strlen(kMarkerSuffix) != name.size()) {
      continue;
    }
    const int fd = ::open(entry.path().c_str(), O_RDWR | O_CLOEXEC);
    if (fd < 0) continue;
    if (::flock(fd, LOCK_EX | LOCK_NB) == 0) {  // no owner holds it: the owner died
      const std::filesystem::path file = dir / name.substr(0, suffix);
      std::error_code remove_error;
      if (std::filesystem::remove(file, remove_error)) ++removed;
      ::unlink(entry.path().c_str());
    }
    ::close(fd);
  }
  return removed;
}

}  // namespace octcal::dds
