#include "services/dds/in_place_volume.h"

#include <stdexcept>
#include <utility>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastcdr/exceptions/Exception.h>

#include "services/dds/conversions.h"

namespace octcal::dds {

// The order of the fields is idl/octcal.idl's; in_place_volume_test compares every field with
// the generated deserialiser's.
InPlaceFields ParseInPlace(const std::uint8_t* cdr) {
  if (cdr == nullptr) throw std::invalid_argument("OctVolume: no serialized bytes");
  eprosima::fastcdr::FastBuffer buffer(reinterpret_cast<char*>(const_cast<std::uint8_t*>(cdr)), kInPlaceFieldBytes);
  eprosima::fastcdr::Cdr in(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN, eprosima::fastcdr::Cdr::DDS_CDR);
  InPlaceFields out;
  std::uint32_t voxel_bytes = 0;
  try {
    in.read_encapsulation();
    msg::OctVolume& f = out.fields;
    f.header().deserialize(in);
    in >> f.nx() >> f.ny() >> f.nz() >> f.dx_mm() >> f.dy_mm() >> f.dz_mm();
    std::uint32_t voxel_type = 0;
    in >> voxel_type;
    f.voxel_type(static_cast<msg::VoxelType>(voxel_type));
    in >> f.flat_slide();
    in >> voxel_bytes;  // the sequence's length
  } catch (const eprosima::fastcdr::exception::Exception& e) {
    throw std::invalid_argument(std::string("OctVolume: its fields do not parse (") + e.what() + ")");
  }
  if (voxel_bytes > kMaxVolumeBytes) {
    throw std::invalid_argument("OctVolume.data has " + std::to_string(voxel_bytes) +
                                " bytes, more than its bound of " + std::to_string(kMaxVolumeBytes));
  }
  if (in.endianness() != eprosima::fastcdr::Cdr::DEFAULT_ENDIAN && out.fields.voxel_type() != msg::VOXEL_UINT8) {
    throw std::invalid_argument("OctVolume: multi-byte voxels in the other byte order cannot be read in place");
  }
  out.voxels = cdr + in.getSerializedDataLength();
  out.voxel_bytes = voxel_bytes;
  return out;
}

LoanedVolume::LoanedVolume(eprosima::fastdds::dds::DataReader* reader, SharedPageReleaser* releaser,
                           std::unique_ptr<Sequence> samples,
                           std::unique_ptr<eprosima::fastdds::dds::SampleInfoSeq> infos,
                           std::shared_ptr<const SharedMappingCopy> pool, bool gone)
    : reader_(reader),
      releaser_(releaser),
      pool_(std::move(pool)),
      samples_(std::move(samples)),
      infos_(std::move(infos)) {
  if (gone) {
    problem_ = "OctVolume: its writer left before it was read (the writer's pool is unmapped)";
    return;
  }
  // The loaned pointer is just past the encapsulation (Fast DDS's plain-type loans).
  const auto* cdr = static_cast<const std::uint8_t*>(sample()) -
                    eprosima::fastrtps::rtps::SerializedPayload_t::representation_header_size;
  try {
    parsed_ = ParseInPlace(cdr);
    const void* original_voxels = static_cast<const std::uint8_t*>(samples_->buffer()[0]) +
                                  (parsed_.voxels - static_cast<const std::uint8_t*>(sample()));
    if (pool_ && !pool_->Holds(original_voxels, parsed_.voxel_bytes)) {
      throw std::invalid_argument("OctVolume: its " + std::to_string(parsed_.voxel_bytes) +
                                  " voxel bytes run past the writer's pool");
    }
  } catch (const std::invalid_argument& e) {
    problem_ = e.what();
  }
}

const void* LoanedVolume::sample() const {
  const void* loaned = samples_->buffer()[0];
  return pool_ ? pool_->Translate(loaned) : loaned;
}

LoanedVolume::LoanedVolume(LoanedVolume&& other) noexcept
    : reader_(std::exchange(other.reader_, nullptr)),
      releaser_(other.releaser_),
      pool_(std::move(other.pool_)),
      samples_(std::move(other.samples_)),
      infos_(std::move(other.infos_)),
      parsed_(std::move(other.parsed_)),
      viewed_(other.viewed_),
      problem_(std::move(other.problem_)) {}

LoanedVolume::~LoanedVolume() {
  if (!reader_) return;
  if (viewed_) releaser_->Release(parsed_.voxels, parsed_.voxel_bytes);
  reader_->return_loan(*samples_, *infos_);
}

Volume LoanedVolume::View() const {
  if (!problem_.empty()) throw std::invalid_argument(problem_);
  Volume view = ViewOf(parsed_.fields, parsed_.voxels, parsed_.voxel_bytes);
  viewed_ = true;
  return view;
}

// Fast DDS finds the slot's sequence number at a fixed offset before the sample: given the
// copy's address, it reads the copy, never its own mapping, which may be gone. A loan whose
// bytes were never read (View throws) has nothing to invalidate.
bool LoanedVolume::StillValid() const { return !problem_.empty() || reader_->is_sample_valid(sample(), &(*infos_)[0]); }

InPlaceVolumeReader::InPlaceVolumeReader(Node& node, const TopicSpec& spec, PageRelease page_release,
                                         std::string_view reader_profile)
    : node_(node), releaser_(page_release) {
  auto* topic = node.TopicFor(spec, new OctVolumeInPlaceTypeSupport());
  reader_ = node.CreateReader(TopicSpec{spec.name, spec.type, reader_profile}, topic, nullptr);
}

InPlaceVolumeReader::~InPlaceVolumeReader() { node_.DeleteReader(reader_); }

int InPlaceVolumeReader::matched_writers() const { return MatchedWriters(reader_); }

std::optional<LoanedVolume> InPlaceVolumeReader::TakeNext(std::chrono::milliseconds wait) {
  using eprosima::fastrtps::types::ReturnCode_t;
  const auto deadline = std::chrono::steady_clock::now() + wait;
  do {
    auto samples = std::make_unique<LoanedVolume::Sequence>();
    auto infos = std::make_unique<eprosima::fastdds::dds::SampleInfoSeq>();
    while (reader_->take(*samples, *infos, 1) == ReturnCode_t::RETCODE_OK) {
      if (!(*infos)[0].valid_data) {
        reader_->return_loan(*samples, *infos);
        continue;
      }
      // Read through this process's own copy of the writer's pool (see the file comment): made
      // once per writer (a new writer has a new pool), before a byte of the sample is read.
      const auto* cdr = static_cast<const std::uint8_t*>(samples->buffer()[0]) -
                        eprosima::fastrtps::rtps::SerializedPayload_t::representation_header_size;
      const auto& writer = (*infos)[0].sample_identity.writer_guid();
      bool gone = false;
      if (!pool_ || !(pool_writer_ == writer) || !pool_->Holds(cdr, kInPlaceFieldBytes)) {
        SharedMappingCopy::Outcome outcome;
        pool_ = SharedMappingCopy::Of(cdr, kInPlaceFieldBytes, &outcome);
        pool_writer_ = writer;
        gone = outcome == SharedMappingCopy::Outcome::kGone;
      }
      return LoanedVolume(reader_, &releaser_, std::move(samples), std::move(infos), pool_, gone);
    }
  } while (WaitForUnread(reader_, deadline));
  return std::nullopt;
}

}  // namespace octcal::dds
