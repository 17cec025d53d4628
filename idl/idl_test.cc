// The generated types round-trip through Fast DDS's CDR serialisation, as they will on the wire.

#include <gtest/gtest.h>

#include "octcalPubSubTypes.h"

namespace octcal {
namespace {

template <typename PubSubType, typename T>
T RoundTrip(const T& sample) {
  PubSubType type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(const_cast<T*>(&sample))());
  EXPECT_TRUE(type.serialize(const_cast<T*>(&sample), &payload));
  T back;
  EXPECT_TRUE(type.deserialize(&payload, &back));
  return back;
}

TEST(IdlTest, VolumeRoundTripsWithItsData) {
  msg::OctVolume v;
  v.header().source_time_ns(1234567890123ULL);
  v.header().move_id(7);
  v.header().acquisition_id(8);
  v.nx(4);
  v.ny(3);
  v.nz(5);
  v.dx_mm(0.0059);
  v.voxel_type(msg::VOXEL_UINT8);
  v.data().resize(60);
  for (std::size_t n = 0; n < 60; ++n) v.data()[n] = static_cast<std::uint8_t>(n * 3);
  const msg::OctVolume back = RoundTrip<msg::OctVolumePubSubType>(v);
  EXPECT_EQ(back.header().move_id(), 7u);
  EXPECT_EQ(back.header().source_time_ns(), 1234567890123ULL);
  EXPECT_EQ(back.nz(), 5);
  EXPECT_DOUBLE_EQ(back.dx_mm(), 0.0059);
  EXPECT_EQ(back.data(), v.data());
}

TEST(IdlTest, CalibrationRoundTrips) {
  msg::HandEyeCalibration c;
  c.method("robust");
  for (int n = 0; n < 16; ++n) c.matrix()[static_cast<std::size_t>(n)] = n * 0.5;
  c.frames_used(31);
  c.predicted_tre_mm(0.0033);
  const msg::HandEyeCalibration back = RoundTrip<msg::HandEyeCalibrationPubSubType>(c);
  EXPECT_EQ(back.method(), "robust");
  EXPECT_EQ(back.matrix(), c.matrix());
  EXPECT_EQ(back.frames_used(), 31u);
}

TEST(IdlTest, TipObservationCarriesItsStatus) {
  msg::TipObservation t;
  t.status(msg::TIP_OUT_OF_VIEW);
  t.message("the tip is within 0.05 mm of the field's edge");
  t.header().move_id(3);
  const msg::TipObservation back = RoundTrip<msg::TipObservationPubSubType>(t);
  EXPECT_EQ(back.status(), msg::TIP_OUT_OF_VIEW);
  EXPECT_EQ(back.message(), t.message());
  EXPECT_EQ(back.header().move_id(), 3u);
}

}  // namespace
}  // namespace octcal
