#pragma once

/// @file
/// Volumes read where Fast DDS holds them, without deserialising: in the writer's shared pool
/// (data sharing, one host) or in the reader's history (a volume from another host).
///
/// The reader registers OctVolume with a type support that calls the type plain. Fast DDS then
/// loans the sample's serialized bytes (just past the 4-byte encapsulation) instead of
/// deserialising them into an msg::OctVolume. The CDR of an OctVolume is its fixed-size fields,
/// then the voxels' count and the voxels themselves: the fields are parsed (a few dozen bytes)
/// and the voxels read in place. Writers keep the generated type support (OctVolume is not
/// plain to them), so they serialise only the voxels a volume has, and every other reader of the
/// topic (recorder, echo, distortion correction) deserialises as usual: only this process's view
/// of the bytes differs. Fast DDS's own zero-copy loans need a fixed-size type, which would put
/// the 256 MiB bound on the wire for every volume.
///
/// A volume in the writer's pool is read through this process's own mapping of the pool
/// (SharedMappingCopy), never through Fast DDS's: Fast DDS unmaps the pool when the writer
/// leaves, and a volume being read then must not take the reader down with it (issue #22).

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include <fastdds/dds/core/LoanableSequence.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>

#include "common/volume/volume.h"
#include "octcal.h"
#include "services/dds/node.h"
#include "services/dds/shared_pages.h"
#include "services/dds/topic_types.h"

namespace octcal::dds {

/// OctVolume as a reader that reads volumes in place registers it (see the file comment). Use it
/// only through InPlaceVolumeReader: a loaned "sample" is CDR bytes, not an msg::OctVolume.
class OctVolumeInPlaceTypeSupport : public OctVolumeTypeSupport {
 public:
  bool is_plain() const override { return true; }
};

/// The most bytes ParseInPlace reads (Fast DDS sizes a volume's buffer for the type's bound).
/// The fields before `data` take 72 with the encapsulation and the voxels' count: a 20-byte
/// header, three sizes, three spacings, the voxel type and the flag, with their alignment.
inline constexpr std::size_t kInPlaceFieldBytes = 256;

/// The fields of an OctVolume whose CDR starts at `cdr` (the encapsulation), and where its
/// voxels are. Reads at most kInPlaceFieldBytes before it knows the voxel count, and checks the
/// count against dds::kMaxVolumeBytes (dds::ViewOf then checks it against the sizes). Throws
/// std::invalid_argument naming what is wrong; uint16 and float32 voxels of the other byte order
/// cannot be read in place and are refused too.
struct InPlaceFields {
  msg::OctVolume fields;  ///< Every field but `data`, which stays empty.
  const std::uint8_t* voxels = nullptr;
  std::size_t voxel_bytes = 0;
};
InPlaceFields ParseInPlace(const std::uint8_t* cdr);

/// One volume loaned from an InPlaceVolumeReader, which it must not outlive; returns the loan
/// when destroyed, after giving back the pages of its voxels, if they were viewed, as the
/// reader's PageRelease says (a loan only looked at for its fields has none to give back).
/// Move-only.
class LoanedVolume {
 public:
  LoanedVolume(LoanedVolume&& other) noexcept;
  LoanedVolume& operator=(LoanedVolume&&) = delete;
  LoanedVolume(const LoanedVolume&) = delete;
  LoanedVolume& operator=(const LoanedVolume&) = delete;
  ~LoanedVolume();

  /// Every field but `data` (empty); default values when the bytes did not parse.
  const msg::OctVolume& fields() const { return parsed_.fields; }
  /// The volume over the loaned voxels, valid while this loan lives. Throws
  /// std::invalid_argument when the sample does not describe a volume (as dds::FromMsg).
  Volume View() const;
  /// False when the writer has reused the shared pool's slot since the loan was taken (data
  /// sharing): what was read from the voxels since may be another volume's. Ask after reading.
  /// (Fast DDS checks only while the writer is matched: a writer that reused the slot and then
  /// left between the loan and this call goes unnoticed.) True for a loan that View refuses.
  bool StillValid() const;

 private:
  friend class InPlaceVolumeReader;
  using Sequence = eprosima::fastdds::dds::LoanableSequence<msg::OctVolume>;
  /// `pool`: this process's copy of the writer's pool that holds the sample, or nullptr when the
  /// sample is in private memory; `gone`: the sample's memory is unmapped already (not read).
  LoanedVolume(eprosima::fastdds::dds::DataReader* reader, SharedPageReleaser* releaser,
               std::unique_ptr<Sequence> samples, std::unique_ptr<eprosima::fastdds::dds::SampleInfoSeq> infos,
               std::shared_ptr<const SharedMappingCopy> pool, bool gone);
  /// The loaned sample (just past the encapsulation) where this process reads it.
  const void* sample() const;

  eprosima::fastdds::dds::DataReader* reader_;
  SharedPageReleaser* releaser_;
  std::shared_ptr<const SharedMappingCopy> pool_;  ///< Outlives Fast DDS's mapping of the pool.
  std::unique_ptr<Sequence> samples_;
  std::unique_ptr<eprosima::fastdds::dds::SampleInfoSeq> infos_;
  InPlaceFields parsed_;
  mutable bool viewed_ = false;  ///< View() handed out the voxels.
  std::string problem_;          ///< Why the bytes do not parse; empty when they do.
};

/// Takes volumes from one topic in place (pull mode, like Reader::TakeNext: with a KEEP_ALL
/// profile of bounded depth the writer is held back until the detection is ready). A volume in
/// the writer's shared pool has its pages given back when its loan ends, as `page_release`
/// says (services/dds/shared_pages.h). `reader_profile` is the reader's QoS profile:
/// kInPlaceVolumeReaderProfile (lossless) or kLatestVolumeReaderProfile (the newest volume
/// only; the writer is not held, so a slot can be reused under a loan: see StillValid). Throws
/// std::runtime_error like Reader when an entity cannot be created.
class InPlaceVolumeReader {
 public:
  InPlaceVolumeReader(Node& node, const TopicSpec& spec, PageRelease page_release = PageRelease::kAuto,
                      std::string_view reader_profile = kInPlaceVolumeReaderProfile);
  ~InPlaceVolumeReader();
  InPlaceVolumeReader(const InPlaceVolumeReader&) = delete;
  InPlaceVolumeReader& operator=(const InPlaceVolumeReader&) = delete;

  /// The next volume with data, waiting up to `wait` for one; nullopt if none came.
  std::optional<LoanedVolume> TakeNext(std::chrono::milliseconds wait);
  int matched_writers() const;

 private:
  Node& node_;
  SharedPageReleaser releaser_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
  std::shared_ptr<const SharedMappingCopy> pool_;  ///< The copy of the last writer's pool.
  eprosima::fastrtps::rtps::GUID_t pool_writer_;   ///< That writer.
};

}  // namespace octcal::dds
