#include "common/volume/volume.h"

#include <cmath>
#include <sstream>

namespace octcal {

std::string ToString(VoxelType type) {
  switch (type) {
    case VoxelType::kUint8: return "uint8";
    case VoxelType::kUint16: return "uint16";
    case VoxelType::kFloat32: return "float32";
  }
  return "unknown";
}

std::size_t BytesPerVoxel(VoxelType type) {
  switch (type) {
    case VoxelType::kUint8: return 1;
    case VoxelType::kUint16: return 2;
    case VoxelType::kFloat32: return 4;
  }
  return 0;
}

int OpenCvDepth(VoxelType type) {
  switch (type) {
    case VoxelType::kUint8: return CV_8U;
    case VoxelType::kUint16: return CV_16U;
    case VoxelType::kFloat32: return CV_32F;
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
      why << "spacing " << spacing_names[a] << " = " << spacings[a]
          << " mm is not a finite positive number";
      if (error) *error = why.str();
      return false;
    }
  }
  return true;
}

bool VolumeGeometry::operator==(const VolumeGeometry& o) const {
  return nx == o.nx && ny == o.ny && nz == o.nz && dx_mm == o.dx_mm && dy_mm == o.dy_mm &&
         dz_mm == o.dz_mm;
}

Volume::Volume(VoxelType type, const VolumeGeometry& geometry) : type_(type), geometry_(geometry) {
  std::string error;
  if (!geometry.IsValid(&error)) throw std::invalid_argument("invalid volume geometry: " + error);
  bytes_.assign(geometry.voxel_count() * BytesPerVoxel(type), 0);
}

Volume::Volume(VoxelType type, const VolumeGeometry& geometry, std::vector<std::uint8_t>&& bytes)
    : type_(type), geometry_(geometry) {
  std::string error;
  if (!geometry.IsValid(&error)) throw std::invalid_argument("invalid volume geometry: " + error);
  const std::size_t needed = geometry.voxel_count() * BytesPerVoxel(type);
  if (bytes.size() != needed) {
    throw std::invalid_argument("volume data has " + std::to_string(bytes.size()) + " bytes, " + std::to_string(geometry.nx) +
                                "×" + std::to_string(geometry.ny) + "×" + std::to_string(geometry.nz) + " " +
                                ToString(type) + " needs " + std::to_string(needed));
  }
  bytes_ = std::move(bytes);
}

std::vector<std::uint8_t> Volume::ReleaseBytes() {
  geometry_ = VolumeGeometry{};
  return std::move(bytes_);
}

void Volume::CheckType(VoxelType requested) const {
  if (requested != type_) {
    throw std::logic_error("volume holds " + ToString(type_) + " voxels, not " +
                           ToString(requested));
  }
}

double Volume::ValueAtOffset(std::size_t o) const {
  switch (type_) {
    case VoxelType::kUint8: return bytes_[o];
    case VoxelType::kUint16: return reinterpret_cast<const std::uint16_t*>(bytes_.data())[o];
    case VoxelType::kFloat32: return reinterpret_cast<const float*>(bytes_.data())[o];
  }
  return 0.0;
}

cv::Mat Volume::BScan(int j) {
  if (j < 0 || j >= geometry_.ny) {
    throw std::out_of_range("B-scan index " + std::to_string(j) + " is outside [0, " +
                            std::to_string(geometry_.ny) + ")");
  }
  return cv::Mat(geometry_.nx, geometry_.nz, CV_MAKETYPE(OpenCvDepth(type_), 1),
                 bytes_.data() + Offset(0, j, 0) * BytesPerVoxel(type_));
}

cv::Mat Volume::BScan(int j) const { return const_cast<Volume*>(this)->BScan(j); }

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
