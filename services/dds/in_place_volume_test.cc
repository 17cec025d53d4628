// Volumes read in place: the fields parsed from the CDR agree with the generated deserialiser,
// bad bytes are refused with a reason, and volumes written by the ordinary type support arrive
// through DDS with their voxels read where Fast DDS holds them.

#include "services/dds/in_place_volume.h"

#include <atomic>
#include <thread>

#include <gtest/gtest.h>

#include "services/dds/conversions.h"
#include "tests/domains.h"

namespace octcal {
namespace {

msg::OctVolume Sample(std::uint32_t move_id, msg::VoxelType type = msg::VOXEL_UINT8, std::uint32_t nx = 6,
                      std::uint32_t ny = 5, std::uint32_t nz = 9) {
  msg::OctVolume s;
  s.header(dds::MakeHeader(4242, move_id, 7 * move_id));
  s.nx(nx);
  s.ny(ny);
  s.nz(nz);
  s.dx_mm(0.0059);
  s.dy_mm(0.0244);
  s.dz_mm(0.0025);
  s.voxel_type(type);
  s.flat_slide(move_id % 2 == 1);
  s.data().resize(std::size_t{nx} * ny * nz * (type == msg::VOXEL_UINT8 ? 1 : type == msg::VOXEL_UINT16 ? 2 : 4));
  for (std::size_t n = 0; n < s.data().size(); ++n) s.data()[n] = static_cast<std::uint8_t>(n * 31 + move_id);
  return s;
}

// The serialized bytes of a sample, padded as Fast DDS's buffers are (kInPlaceFieldBytes at least).
std::string Padded(const msg::OctVolume& s) {
  std::string bytes = dds::Serialize<dds::OctVolumeTypeSupport>(s);
  bytes.resize(std::max(bytes.size(), dds::kInPlaceFieldBytes), '\0');
  return bytes;
}

void ExpectSameFields(const msg::OctVolume& a, const msg::OctVolume& b) {
  EXPECT_EQ(a.header().source_time_ns(), b.header().source_time_ns());
  EXPECT_EQ(a.header().run_id(), b.header().run_id());
  EXPECT_EQ(a.header().move_id(), b.header().move_id());
  EXPECT_EQ(a.header().acquisition_id(), b.header().acquisition_id());
  EXPECT_EQ(a.nx(), b.nx());
  EXPECT_EQ(a.ny(), b.ny());
  EXPECT_EQ(a.nz(), b.nz());
  EXPECT_EQ(a.dx_mm(), b.dx_mm());
  EXPECT_EQ(a.dy_mm(), b.dy_mm());
  EXPECT_EQ(a.dz_mm(), b.dz_mm());
  EXPECT_EQ(a.voxel_type(), b.voxel_type());
  EXPECT_EQ(a.flat_slide(), b.flat_slide());
}

TEST(InPlaceVolumeTest, FieldsAndVoxelsAgreeWithTheGeneratedDeserialiser) {
  for (msg::VoxelType type : {msg::VOXEL_UINT8, msg::VOXEL_UINT16, msg::VOXEL_FLOAT32}) {
    const msg::OctVolume sent = Sample(3, type);
    const std::string bytes = Padded(sent);
    const msg::OctVolume generated = dds::Deserialize<dds::OctVolumeTypeSupport>(bytes);
    const dds::InPlaceFields parsed = dds::ParseInPlace(reinterpret_cast<const std::uint8_t*>(bytes.data()));
    ExpectSameFields(parsed.fields, generated);
    EXPECT_TRUE(parsed.fields.data().empty());
    ASSERT_EQ(parsed.voxel_bytes, generated.data().size());
    EXPECT_TRUE(std::equal(generated.data().begin(), generated.data().end(), parsed.voxels));
    // The voxels are read where they are, inside the serialized bytes.
    EXPECT_GE(parsed.voxels, reinterpret_cast<const std::uint8_t*>(bytes.data()));
    EXPECT_LE(parsed.voxels + parsed.voxel_bytes, reinterpret_cast<const std::uint8_t*>(bytes.data()) + bytes.size());
    const Volume view = dds::ViewOf(parsed.fields, parsed.voxels, parsed.voxel_bytes);
    EXPECT_TRUE(view.is_view());
    EXPECT_EQ(view.geometry(), dds::FromMsg(generated).geometry());
  }
}

TEST(InPlaceVolumeTest, RefusesBytesThatDoNotDescribeAVolume) {
  EXPECT_THROW(dds::ParseInPlace(nullptr), std::invalid_argument);

  // A voxel count beyond the type's bound (a corrupt or hostile sample) is refused before
  // anything is read past the fields.
  msg::OctVolume sent = Sample(1);
  std::string bytes = Padded(sent);
  const dds::InPlaceFields parsed = dds::ParseInPlace(reinterpret_cast<const std::uint8_t*>(bytes.data()));
  const std::size_t count_at =
      static_cast<std::size_t>(parsed.voxels - reinterpret_cast<const std::uint8_t*>(bytes.data())) - 4;
  const std::uint32_t huge = 0xFFFFFFF0u;
  std::memcpy(&bytes[count_at], &huge, 4);
  try {
    dds::ParseInPlace(reinterpret_cast<const std::uint8_t*>(bytes.data()));
    ADD_FAILURE() << "a voxel count beyond the bound was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("bound"), std::string::npos) << e.what();
  }

  // Sizes that do not match the voxels: the view names both.
  sent.nz(10);
  const std::string mismatched = Padded(sent);
  const dds::InPlaceFields wrong = dds::ParseInPlace(reinterpret_cast<const std::uint8_t*>(mismatched.data()));
  try {
    dds::ViewOf(wrong.fields, wrong.voxels, wrong.voxel_bytes);
    ADD_FAILURE() << "voxels that do not fill the sizes were accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("270 bytes"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("needs 300"), std::string::npos) << e.what();
  }
}

// Through Fast DDS with the project's volume profile (deploy/fastdds_profiles.xml, or the file
// in FASTRTPS_DEFAULT_PROFILES_FILE), between participants as between two processes: Fast DDS's
// intra-process shortcut is off.
class InPlaceVolumeDdsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { dds::DeliverBetweenParticipantsAsBetweenProcesses(); }
  // Both ends matched: a volatile volume written before the reader knows the writer is not
  // delivered to it.
  static bool Matched(const dds::Writer<dds::OctVolumeTypeSupport>& writer, const dds::InPlaceVolumeReader& reader) {
    if (!writer.WaitForReaders(1, std::chrono::seconds(10))) return false;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (reader.matched_writers() < 1) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }
  static dds::NodeOptions Options(int domain_id, bool writer) {
    dds::NodeOptions o;
    o.domain_id = domain_id;
    o.security_role = writer ? "acquisition" : "tip-detection";  // DDS Security: who may write and read volumes
    return o;
  }
};

// A writer with the ordinary type support, a reader that reads in place: three volumes in
// order with their own fields and voxels.
TEST_F(InPlaceVolumeDdsTest, VolumesWrittenAsUsualArriveReadInPlace) {
  dds::Node writer_node(Options(testing::domains::kInPlaceVolume, true)),
      reader_node(Options(testing::domains::kInPlaceVolume, false));
  dds::Writer<dds::OctVolumeTypeSupport> writer(writer_node, dds::kVolume);
  dds::InPlaceVolumeReader reader(reader_node, dds::kVolume);
  ASSERT_TRUE(Matched(writer, reader));
  for (std::uint32_t move = 1; move <= 3; ++move) {
    msg::OctVolume sent = Sample(move);
    ASSERT_TRUE(writer.WriteWithin(sent, std::chrono::seconds(10), std::chrono::milliseconds(1)));
    std::optional<dds::LoanedVolume> got = reader.TakeNext(std::chrono::seconds(10));
    ASSERT_TRUE(got.has_value()) << "volume " << move << " did not arrive";
    ExpectSameFields(got->fields(), sent);
    const Volume view = got->View();
    ASSERT_EQ(view.byte_size(), sent.data().size());
    EXPECT_TRUE(std::equal(sent.data().begin(), sent.data().end(), view.bytes())) << "volume " << move;
    EXPECT_TRUE(got->StillValid());
  }
  EXPECT_FALSE(reader.TakeNext(std::chrono::milliseconds(50)).has_value());
}

// The writer streams volumes back to back while the reader holds each for 20 ms (a detection's
// time): the profile's pool must keep the slot being read from being reused. With one slot too
// few, 37 of 40 volumes were overwritten by the one two after them while they were read.
TEST_F(InPlaceVolumeDdsTest, AVolumeReadInPlaceIsNotOverwrittenByTheStream) {
  dds::Node writer_node(Options(testing::domains::kInPlaceVolume + 1, true)),
      reader_node(Options(testing::domains::kInPlaceVolume + 1, false));
  dds::Writer<dds::OctVolumeTypeSupport> writer(writer_node, dds::kVolume);
  dds::InPlaceVolumeReader reader(reader_node, dds::kVolume);
  ASSERT_TRUE(Matched(writer, reader));
  constexpr std::uint32_t kVolumes = 24;
  std::atomic<bool> refused{false};
  std::thread stream([&] {
    for (std::uint32_t move = 1; move <= kVolumes; ++move) {
      msg::OctVolume sent = Sample(move);
      if (!writer.WriteWithin(sent, std::chrono::seconds(10), std::chrono::microseconds(200))) refused = true;
    }
  });
  int intact = 0, overwritten = 0;
  for (std::uint32_t move = 1; move <= kVolumes; ++move) {
    std::optional<dds::LoanedVolume> got = reader.TakeNext(std::chrono::seconds(10));
    if (!got) break;
    EXPECT_EQ(got->fields().header().move_id(), move);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const msg::OctVolume expected = Sample(got->fields().header().move_id());
    const Volume view = got->View();
    const bool same = std::equal(expected.data().begin(), expected.data().end(), view.bytes());
    EXPECT_EQ(same, got->StillValid()) << "the slot check disagrees with the voxels, volume " << move;
    (same ? intact : overwritten) += 1;
  }
  stream.join();
  EXPECT_FALSE(refused);
  EXPECT_EQ(intact, static_cast<int>(kVolumes));
  EXPECT_EQ(overwritten, 0);
}

// A volume in the writer's shared pool has its pages given back when its loan ends, so the
// reader holds about one volume's pages however many slots the pool rotates through; kept
// (PageRelease::kNever), every slot it has read stays in its resident set.
TEST_F(InPlaceVolumeDdsTest, GivesBackAVolumesSharedPagesWhenItsLoanEnds) {
  constexpr std::size_t kVolumeBytes = 128 * 64 * 1024;  // 8 MiB
  constexpr std::size_t kPoolSlots = 4;                  // deploy/fastdds_profiles.xml's volume writer
  for (PageRelease policy : {PageRelease::kNever, PageRelease::kAlways}) {
    SCOPED_TRACE("page release " + ToString(policy));
    dds::Node writer_node(Options(testing::domains::kInPlaceVolume + 2, true)),
        reader_node(Options(testing::domains::kInPlaceVolume + 2, false));
    dds::Writer<dds::OctVolumeTypeSupport> writer(writer_node, dds::kVolume);
    dds::InPlaceVolumeReader reader(reader_node, dds::kVolume, policy);
    ASSERT_TRUE(Matched(writer, reader));
    std::optional<MappedRegion> pool;
    bool huge_pages = false;
    for (std::uint32_t move = 1; move <= 2 * kPoolSlots; ++move) {
      msg::OctVolume sent = Sample(move, msg::VOXEL_UINT8, 128, 64, 1024);
      ASSERT_TRUE(writer.WriteWithin(sent, std::chrono::seconds(10), std::chrono::milliseconds(1)));
      std::optional<dds::LoanedVolume> got = reader.TakeNext(std::chrono::seconds(10));
      ASSERT_TRUE(got.has_value()) << "volume " << move << " did not arrive";
      const Volume view = got->View();
      ASSERT_EQ(view.byte_size(), kVolumeBytes);
      EXPECT_TRUE(std::equal(sent.data().begin(), sent.data().end(), view.bytes())) << "volume " << move;
      pool = MappingOf(view.bytes());
      ASSERT_TRUE(pool.has_value() && pool->shared) << "on one host the volume is read in the writer's shared pool";
      if (move == 1) huge_pages = ResidencyOf(*pool).huge_page_bytes > 0;  // while its pages are mapped
    }
    const Residency resident = ResidencyOf(*pool);
    if (policy == PageRelease::kNever) {
      EXPECT_GE(resident.resident_bytes, (kPoolSlots - 1) * kVolumeBytes);
    } else {
      // What stays: at most the page holding each slot's header (Fast DDS reads it when the
      // slot's next sample comes) and the pool's own bookkeeping (a page was seen; 64 KiB
      // allowed).
      const std::size_t page = huge_pages ? std::size_t{2} << 20 : 4096;
      EXPECT_LE(resident.resident_bytes, kPoolSlots * page + (64 << 10));
    }
  }
}

}  // namespace
}  // namespace octcal
