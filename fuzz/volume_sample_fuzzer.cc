// A hostile DDS peer's OctVolume: the fuzz bytes are the sample's serialized payload (CDR with
// its encapsulation), deserialised by the type support the services register, then made into a
// Volume by dds::FromMsg and dds::TakeVoxels, and read in place as the tip detection reads it
// (dds::ParseInPlace, dds::ViewOf). Each gives a volume whose voxels are exactly the bytes its
// geometry needs, or a std::invalid_argument; nothing else.

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "services/dds/conversions.h"
#include "services/dds/in_place_volume.h"
#include "services/dds/topic_types.h"

namespace {

void CheckVolume(const octcal::Volume& volume) {
  if (volume.byte_size() != volume.voxel_count() * octcal::BytesPerVoxel(volume.type())) std::abort();
  std::string error;
  if (!volume.geometry().IsValid(&error)) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > octcal::dds::kMaxVolumeBytes) return 0;
  octcal::dds::OctVolumeTypeSupport type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<std::uint32_t>(size));
  if (size > 0) std::memcpy(payload.data, data, size);
  payload.length = static_cast<std::uint32_t>(size);
  octcal::msg::OctVolume sample;
  if (type.deserialize(&payload, &sample)) {
    try {
      CheckVolume(octcal::dds::FromMsg(sample));
      octcal::dds::ToJson(sample).dump();
      CheckVolume(octcal::dds::TakeVoxels(&sample));
    } catch (const std::invalid_argument&) {
    }
  }

  // In place: Fast DDS's buffer is at least kInPlaceFieldBytes past the encapsulation (it is
  // sized for the type's bound); the voxels are used only if they lie within what was sent.
  std::vector<std::uint8_t> buffer(std::max(size, octcal::dds::kInPlaceFieldBytes + 4), 0);
  if (size > 0) std::memcpy(buffer.data(), data, size);
  try {
    const octcal::dds::InPlaceFields parsed = octcal::dds::ParseInPlace(buffer.data());
    const std::uint8_t* end = buffer.data() + size;
    if (parsed.voxels >= buffer.data() && parsed.voxels <= end &&
        parsed.voxel_bytes <= static_cast<std::size_t>(end - parsed.voxels)) {
      CheckVolume(octcal::dds::ViewOf(parsed.fields, parsed.voxels, parsed.voxel_bytes));
    }
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
