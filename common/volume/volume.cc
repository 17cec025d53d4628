#include "common/volume/volume.h"

#include <cmath>
#include <sstream>

namespace octcal {

std::size_t BytesPerVoxel(VoxelType type) {
  switch (type) {
    case VoxelType::kUint8:
      return 1;
    case VoxelType::kUint16:
      return 2;
    case VoxelType::kFloat32:
      return 4;
  }
  return 0;
}

int OpenCvDepth(VoxelType type) {
  switch (type) {
    case VoxelType::kUint8:
      return CV_8U;
    case VoxelType::kUint16:
      return CV_16U;
    case VoxelType::kFloat32:
      return CV_32F;
  }
  return CV_8U;
}

bool VolumeGeometry::IsValid(std::string* error) const {
  std::ostringstream why;
  const int counts[3] = {nx, ny, nz};
  const char* names[3] = {"Nx", "Ny", "Nz"};
  for (int a = 0; a < 3; ++a) {
    if (counts[a] < 1 || counts[a] > kMaxSamplesPerAxis) {
      why << names[a] << " = " << counts[a] << " is outside [1, " << kMaxSamplesPerAxis << "]";
      if (error) *error = why.str();
      return false;
    }
  }
  if (voxel_count() > kMaxVoxels) {
    why << "Nx·Ny·Nz = " << voxel_count() << " voxels exceeds the limit of " << kMaxVoxels;
    if (error) *error = why.str();
    return false;
  }
  const double spacings[3] = {dx_mm, dy_mm, dz_mm};
  const char* spacing_names[3] = {"dx", "dy", "dz"};
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(spacings[a]) || spacings[a] <= 0.0) {
      why << "spacing " << spacing_names[a] << " = " << spacings[a] << " mm is not a finite positive number";
      if (error) *error = why.str();
      return false;
    }
  }
  return true;
}

bool VolumeGeometry::operator==(const VolumeGeometry& o) const {
  return nx == o.nx && ny == o.ny && nz == o.nz && dx_mm == o.dx_mm && dy_mm == o.dy_mm && dz_mm == o.dz_mm;
}

Volume::Volume(VoxelType type, const VolumeGeometry& geometry) : type_(type), geometry_(geometry) {
  std::string error;
  if (!geometry.IsValid(&error)) throw std::invalid_argument("invalid volume geometry: " + error);
  bytes_.assign(geometry.voxel_count() * BytesPerVoxel(type), 0);
}

namespace {

// Throws std::invalid_argument unless `geometry` is valid and holds `byte_count` bytes of `type`.
void RequireBytesFor(VoxelType type, const VolumeGeometry& geometry, std::size_t byte_count) {
  std::string error;
  if (!geometry.IsValid(&error)) throw std::invalid_argument("invalid volume geometry: " + error);
  const std::size_t needed = geometry.voxel_count() * BytesPerVoxel(type);
  if (byte_count != needed) {
    throw std::invalid_argument("volume data has " + std::to_string(byte_count) + " bytes, " +
                                std::to_string(geometry.nx) + "×" + std::to_string(geometry.ny) + "×" +
                                std::to_string(geometry.nz) + " " + ToString(type) + " needs " +
                                std::to_string(needed));
  }
}

}  // namespace

Volume::Volume(VoxelType type, const VolumeGeometry& geometry, std::vector<std::uint8_t>&& bytes)
    : type_(type), geometry_(geometry) {
  RequireBytesFor(type, geometry, bytes.size());
  bytes_ = std::move(bytes);
}

Volume Volume::View(VoxelType type, const VolumeGeometry& geometry, const std::uint8_t* bytes, std::size_t byte_count) {
  RequireBytesFor(type, geometry, byte_count);
  if (bytes == nullptr) throw std::invalid_argument("a volume view needs voxels, got a null pointer");
  Volume view;
  view.type_ = type;
  view.geometry_ = geometry;
  view.view_ = bytes;
  view.view_size_ = byte_count;
  return view;
}

Volume::Volume(const Volume& other)
    : type_(other.type_), geometry_(other.geometry_), bytes_(other.bytes(), other.bytes() + other.byte_size()) {}

Volume& Volume::operator=(const Volume& other) {
  if (this != &other) *this = Volume(other);
  return *this;
}

std::vector<std::uint8_t> Volume::ReleaseBytes() {
  CheckOwned();
  geometry_ = VolumeGeometry{};
  return std::move(bytes_);
}

std::uint8_t* Volume::bytes() {
  CheckOwned();
  return bytes_.data();
}

void Volume::CheckOwned() const {
  if (view_) throw std::logic_error("this volume is a read-only view of voxels it does not own");
}

void Volume::CheckType(VoxelType requested) const {
  if (requested != type_) {
    throw std::logic_error("volume holds " + ToString(type_) + " voxels, not " + ToString(requested));
  }
}

double Volume::ValueAtOffset(std::size_t o) const {
  const std::uint8_t* b = bytes();
  switch (type_) {
    case VoxelType::kUint8:
      return b[o];
    case VoxelType::kUint16:
      return reinterpret_cast<const std::uint16_t*>(b)[o];
    case VoxelType::kFloat32:
      return reinterpret_cast<const float*>(b)[o];
  }
  return 0.0;
}

cv::Mat Volume::BScanOver(const std::uint8_t* b, int j) const {
  if (j < 0 || j >= geometry_.ny) {
    throw std::out_of_range("B-scan index " + std::to_string(j) + " is outside [0, " + std::to_string(geometry_.ny) +
                            ")");
  }
  // OpenCV has no read-only Mat: the const overload hands out the const voxels by contract.
  return cv::Mat(geometry_.nx, geometry_.nz, CV_MAKETYPE(OpenCvDepth(type_), 1),
                 const_cast<std::uint8_t*>(b) + Offset(0, j, 0) * BytesPerVoxel(type_));
}

cv::Mat Volume::BScan(int j) { return BScanOver(bytes(), j); }

cv::Mat Volume::BScan(int j) const { return BScanOver(bytes(), j); }

Volume Volume::ToUint8(double lo, double hi) const {
  if (!(hi > lo)) throw std::invalid_argument("ToUint8: need hi > lo");
  Volume out(VoxelType::kUint8, geometry_);
  const double scale = 255.0 / (hi - lo);
  for (int j = 0; j < geometry_.ny; ++j) {
    cv::Mat dst = out.BScan(j);
    BScan(j).convertTo(dst, CV_8U, scale, -lo * scale);
  }
  return out;
}

}  // namespace octcal
