#pragma once

/// @file
/// An OCT volume as design.md §2 fixes it: Nx A-scans per B-scan (fast axis X), Ny B-scans (slow
/// axis Y), Nz depth samples per A-scan (Z grows downward, away from the objective). Voxel
/// (i, j, k) sits at raw coordinates (i·dx, j·dy, k·dz) mm and at memory offset
/// (j·Nx + i)·Nz + k: depth is fastest, so one A-scan is contiguous and one B-scan is a
/// contiguous Nx × Nz block.

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "common/base/enum_names.h"

namespace octcal {

enum class VoxelType { kUint8, kUint16, kFloat32 };

/// "uint8", "uint16" or "float32".
inline constexpr EnumNames<VoxelType, 3> kVoxelTypeNames{
    {{VoxelType::kUint8, "uint8"}, {VoxelType::kUint16, "uint16"}, {VoxelType::kFloat32, "float32"}}};
inline std::string ToString(VoxelType type) { return NameOf(kVoxelTypeNames, type); }
/// Bytes per voxel: 1, 2 or 4.
std::size_t BytesPerVoxel(VoxelType type);

template <typename T>
constexpr VoxelType VoxelTypeOf();
template <>
constexpr VoxelType VoxelTypeOf<std::uint8_t>() {
  return VoxelType::kUint8;
}
template <>
constexpr VoxelType VoxelTypeOf<std::uint16_t>() {
  return VoxelType::kUint16;
}
template <>
constexpr VoxelType VoxelTypeOf<float>() {
  return VoxelType::kFloat32;
}

/// Sample counts and spacings of a volume. Spacings in mm.
struct VolumeGeometry {
  int nx = 0;  ///< A-scans per B-scan (fast lateral axis X).
  int ny = 0;  ///< B-scans (slow lateral axis Y).
  int nz = 0;  ///< Depth samples per A-scan (Z, downward).
  double dx_mm = 0.0;
  double dy_mm = 0.0;
  double dz_mm = 0.0;

  /// Largest sample count accepted per axis, and in total: anything larger is refused before
  /// memory is allocated (a real MI-OCT volume is at most a few thousand samples per axis).
  static constexpr int kMaxSamplesPerAxis = 16384;
  static constexpr std::size_t kMaxVoxels = std::size_t{1} << 31;

  /// True when every count is in [1, kMaxSamplesPerAxis], the product is at most kMaxVoxels and
  /// every spacing is finite and positive; otherwise false with the reason in *error.
  bool IsValid(std::string* error) const;

  std::size_t voxel_count() const {
    return static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny) * static_cast<std::size_t>(nz);
  }
  /// Raw coordinates (mm) of voxel (i, j, k); fractional indices are allowed.
  Eigen::Vector3d RawPoint_mm(double i, double j, double k) const { return {i * dx_mm, j * dy_mm, k * dz_mm}; }
  /// Field of view (mm) spanned by the sample centres: ((N−1)·d per axis).
  Eigen::Vector3d Extent_mm() const { return {(nx - 1) * dx_mm, (ny - 1) * dy_mm, (nz - 1) * dz_mm}; }
  bool operator==(const VolumeGeometry& other) const;
};

/// A volume of uint8, uint16 or float32 voxels. It owns its memory, or, made by View, reads
/// voxels that something else owns (e.g. a DDS sample in shared memory) without copying them.
class Volume {
 public:
  Volume() = default;
  /// A zero-filled volume. Throws std::invalid_argument if `geometry` is not valid.
  Volume(VoxelType type, const VolumeGeometry& geometry);
  /// A volume that takes over `bytes` (design.md §2 layout), without copying them. Throws
  /// std::invalid_argument if `geometry` is not valid or `bytes` is not its size.
  Volume(VoxelType type, const VolumeGeometry& geometry, std::vector<std::uint8_t>&& bytes);

  /// A read-only volume over `byte_count` bytes at `bytes` (design.md §2 layout), which must
  /// outlive it and every view copied from it; copying it with the copy constructor or
  /// assignment copies the voxels into an owning volume. Throws std::invalid_argument like the
  /// constructor above.
  static Volume View(VoxelType type, const VolumeGeometry& geometry, const std::uint8_t* bytes, std::size_t byte_count);

  Volume(const Volume& other);
  Volume& operator=(const Volume& other);
  Volume(Volume&&) = default;
  Volume& operator=(Volume&&) = default;

  /// Hands the voxels back (the volume is empty afterwards), e.g. to a buffer that is reused.
  /// Throws std::logic_error for a view.
  std::vector<std::uint8_t> ReleaseBytes();

  VoxelType type() const { return type_; }
  const VolumeGeometry& geometry() const { return geometry_; }
  bool empty() const { return byte_size() == 0; }
  /// True when the volume reads voxels it does not own (made by View).
  bool is_view() const { return view_ != nullptr; }
  std::size_t voxel_count() const { return geometry_.voxel_count(); }
  std::size_t byte_size() const { return view_ ? view_size_ : bytes_.size(); }

  /// Throws std::logic_error for a view (its voxels are read-only).
  std::uint8_t* bytes();
  const std::uint8_t* bytes() const { return view_ ? view_ : bytes_.data(); }

  /// Typed access to all voxels. Throws std::logic_error if T is not the voxel type (or, for
  /// the non-const one, if the volume is a view).
  template <typename T>
  T* data() {
    CheckType(VoxelTypeOf<T>());
    return reinterpret_cast<T*>(bytes());
  }
  template <typename T>
  const T* data() const {
    CheckType(VoxelTypeOf<T>());
    return reinterpret_cast<const T*>(bytes());
  }

  std::size_t Offset(int i, int j, int k) const {
    return (static_cast<std::size_t>(j) * geometry_.nx + static_cast<std::size_t>(i)) * geometry_.nz +
           static_cast<std::size_t>(k);
  }
  /// Voxel value as double, whatever the type (no bounds check).
  double ValueAt(int i, int j, int k) const { return ValueAtOffset(Offset(i, j, k)); }
  /// Value of the voxel at memory offset `offset` (no bounds check).
  double ValueAtOffset(std::size_t offset) const;

  /// B-scan j as an OpenCV matrix that shares this volume's memory: Nx rows (one A-scan per
  /// row, i) by Nz columns (depth k). Transpose it to display depth downward.
  /// Throws std::out_of_range if j is not in [0, Ny) (and std::logic_error for a view).
  cv::Mat BScan(int j);
  cv::Mat BScan(int j) const;  ///< Read-only by contract (OpenCV has no const Mat).

  /// A copy converted to uint8 by linear mapping of [lo, hi] to [0, 255] (saturating).
  Volume ToUint8(double lo, double hi) const;

 private:
  void CheckType(VoxelType requested) const;
  void CheckOwned() const;
  cv::Mat BScanOver(const std::uint8_t* bytes, int j) const;

  VoxelType type_ = VoxelType::kUint8;
  VolumeGeometry geometry_;
  std::vector<std::uint8_t> bytes_;
  const std::uint8_t* view_ = nullptr;  ///< The voxels of a view; nullptr when owned.
  std::size_t view_size_ = 0;
};

/// OpenCV depth (CV_8U, CV_16U, CV_32F) of a voxel type.
int OpenCvDepth(VoxelType type);

}  // namespace octcal
