#include "common/io/nrrd.h"

#include <teem/nrrd.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>

#include "common/io/input_error.h"

namespace octcal {
namespace {

// Teem reports errors through "biff": a stack of "[nrrd] function: message" lines, outermost
// first. The last line says what is wrong; the rest is Teem's call path.
std::string TakeTeemError() {
  char* raw = biffGetDone(NRRD);
  std::string message = raw ? raw : "unknown Teem error";
  std::free(raw);
  while (!message.empty() && (message.back() == '\n' || message.back() == ' ')) message.pop_back();
  const std::size_t last_line = message.rfind('\n');
  if (last_line != std::string::npos) message.erase(0, last_line + 1);
  const std::size_t colon = message.find(": ");
  if (message.rfind("[nrrd] ", 0) == 0 && colon != std::string::npos) message.erase(0, colon + 2);
  return message;
}

struct NrrdDeleter {
  void operator()(Nrrd* n) const { nrrdNuke(n); }
};
struct IoStateDeleter {
  void operator()(NrrdIoState* s) const { nrrdIoStateNix(s); }
};
using NrrdPtr = std::unique_ptr<Nrrd, NrrdDeleter>;
using IoStatePtr = std::unique_ptr<NrrdIoState, IoStateDeleter>;

[[noreturn]] void Fail(const std::filesystem::path& file, const std::string& what) {
  throw InputError(file.string() + ": " + what);
}

// What the header says, checked, and how its axes map onto (z, x, y).
struct ParsedHeader {
  NrrdHeader header;
  std::array<unsigned, 3> file_axis_of_zxy{};  // file axis holding z, x, y
  bool gzip = false;
};

ParsedHeader CheckHeader(const Nrrd& n, const NrrdIoState& nio, const std::filesystem::path& file) {
  ParsedHeader out;
  if (n.dim != 3) Fail(file, "dimension is " + std::to_string(n.dim) + ", expected 3");
  switch (n.type) {
    case nrrdTypeUChar:
      out.header.type = VoxelType::kUint8;
      break;
    case nrrdTypeUShort:
      out.header.type = VoxelType::kUint16;
      break;
    case nrrdTypeFloat:
      out.header.type = VoxelType::kFloat32;
      break;
    default:
      Fail(file,
           std::string("unsupported type \"") + airEnumStr(nrrdType, n.type) + "\" (expected uint8, uint16 or float)");
  }
  if (nio.encoding == nrrdEncodingGzip) {
    out.gzip = true;
  } else if (nio.encoding != nrrdEncodingRaw) {
    Fail(file, std::string("unsupported encoding \"") + nio.encoding->name + "\" (expected raw or gzip)");
  }
  if (nio.dataFNArr && nio.dataFNArr->len > 0) {
    Fail(file, "detached data files are not supported (put the data in the .nrrd file)");
  }

  // Axis order from labels; none at all means z x y.
  bool any_label = false;
  for (unsigned a = 0; a < 3; ++a) any_label = any_label || (n.axis[a].label != nullptr);
  std::array<bool, 3> seen{false, false, false};
  for (unsigned a = 0; a < 3; ++a) {
    int which = static_cast<int>(a);  // z, x, y in file order
    if (any_label) {
      const char* label = n.axis[a].label ? n.axis[a].label : "";
      if (std::strcmp(label, "z") == 0)
        which = 0;
      else if (std::strcmp(label, "x") == 0)
        which = 1;
      else if (std::strcmp(label, "y") == 0)
        which = 2;
      else
        Fail(file,
             std::string("axis ") + std::to_string(a) + " label \"" + label + "\" is not one of \"z\", \"x\", \"y\"");
      if (seen[which]) Fail(file, std::string("label \"") + label + "\" appears twice");
    }
    seen[which] = true;
    out.file_axis_of_zxy[which] = a;
  }

  VolumeGeometry& g = out.header.geometry;
  const char* axis_names[3] = {"z", "x", "y"};
  int* counts[3] = {&g.nz, &g.nx, &g.ny};
  double* spacings[3] = {&g.dz_mm, &g.dx_mm, &g.dy_mm};
  for (int w = 0; w < 3; ++w) {
    const NrrdAxisInfo& axis = n.axis[out.file_axis_of_zxy[w]];
    if (axis.size > static_cast<std::size_t>(VolumeGeometry::kMaxSamplesPerAxis)) {
      Fail(file, std::string("size of axis ") + axis_names[w] + " is " + std::to_string(axis.size) +
                     ", more than the " + std::to_string(VolumeGeometry::kMaxSamplesPerAxis) + " octcal accepts");
    }
    *counts[w] = static_cast<int>(axis.size);
    if (!std::isfinite(axis.spacing) || axis.spacing <= 0.0) {
      Fail(file, std::string("spacing of axis ") + axis_names[w] +
                     (std::isnan(axis.spacing) ? " is missing or NaN" : " is " + std::to_string(axis.spacing)) +
                     " (need a positive spacing in mm)");
    }
    *spacings[w] = axis.spacing;
  }
  std::string error;
  if (!g.IsValid(&error)) Fail(file, error);
  return out;
}

ParsedHeader LoadHeader(const std::filesystem::path& file) {
  if (!std::filesystem::is_regular_file(file)) Fail(file, "no such file");
  NrrdPtr n(nrrdNew());
  IoStatePtr nio(nrrdIoStateNew());
  nio->skipData = 1;
  if (nrrdLoad(n.get(), file.c_str(), nio.get()) != 0) {
    Fail(file, "cannot read NRRD header: " + TakeTeemError());
  }
  if (nio->format != nrrdFormatNRRD) Fail(file, "is not a NRRD file");
  return CheckHeader(*n, *nio, file);
}

// Byte offset where the attached data starts: just past the blank line ending the header.
std::size_t HeaderLength(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::string text(65536, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  text.resize(static_cast<std::size_t>(in.gcount()));
  const std::size_t end = text.find("\n\n");
  if (end == std::string::npos) Fail(file, "header has no terminating blank line");
  return end + 2;
}

// Checks that the data part has exactly the bytes the header promises. Teem itself reports
// short data; longer data it would silently ignore.
void CheckDataLength(const std::filesystem::path& file, const ParsedHeader& parsed) {
  const std::size_t expected = parsed.header.geometry.voxel_count() * BytesPerVoxel(parsed.header.type);
  const std::size_t file_size = std::filesystem::file_size(file);
  if (!parsed.gzip) {
    const std::size_t header = HeaderLength(file);
    const std::size_t actual = file_size > header ? file_size - header : 0;
    if (actual != expected) {
      Fail(file,
           "raw data has " + std::to_string(actual) + " bytes but sizes and type need " + std::to_string(expected));
    }
    return;
  }
  // A gzip stream ends with ISIZE: the uncompressed length modulo 2^32, little-endian.
  std::ifstream in(file, std::ios::binary);
  in.seekg(-4, std::ios::end);
  unsigned char isize[4] = {0, 0, 0, 0};
  in.read(reinterpret_cast<char*>(isize), 4);
  const std::uint32_t actual = static_cast<std::uint32_t>(isize[0]) | (static_cast<std::uint32_t>(isize[1]) << 8) |
                               (static_cast<std::uint32_t>(isize[2]) << 16) |
                               (static_cast<std::uint32_t>(isize[3]) << 24);
  if (!in || actual != static_cast<std::uint32_t>(expected)) {
    Fail(file, "gzip data decompresses to " + std::to_string(actual) + " bytes but sizes and type need " +
                   std::to_string(expected));
  }
}

}  // namespace

NrrdHeader ReadNrrdHeader(const std::filesystem::path& file) { return LoadHeader(file).header; }

Volume ReadNrrd(const std::filesystem::path& file) {
  const ParsedHeader parsed = LoadHeader(file);
  CheckDataLength(file, parsed);

  NrrdPtr n(nrrdNew());
  if (nrrdLoad(n.get(), file.c_str(), nullptr) != 0) {
    Fail(file, "cannot read NRRD data: " + TakeTeemError());
  }
  Volume volume(parsed.header.type, parsed.header.geometry);
  const std::array<unsigned, 3>& zxy = parsed.file_axis_of_zxy;
  if (zxy[0] == 0 && zxy[1] == 1 && zxy[2] == 2) {
    std::memcpy(volume.bytes(), n->data, volume.byte_size());
    return volume;
  }
  NrrdPtr permuted(nrrdNew());
  unsigned axes[3] = {zxy[0], zxy[1], zxy[2]};
  if (nrrdAxesPermute(permuted.get(), n.get(), axes) != 0) {
    Fail(file, "cannot reorder axes to z x y: " + TakeTeemError());
  }
  std::memcpy(volume.bytes(), permuted->data, volume.byte_size());
  return volume;
}

void WriteNrrd(const Volume& volume, const std::filesystem::path& file, NrrdEncoding encoding) {
  const VolumeGeometry& g = volume.geometry();
  int type = nrrdTypeUChar;
  if (volume.type() == VoxelType::kUint16) type = nrrdTypeUShort;
  if (volume.type() == VoxelType::kFloat32) type = nrrdTypeFloat;

  Nrrd* n = nrrdNew();
  // Teem only reads the wrapped buffer while saving.
  void* data = const_cast<std::uint8_t*>(volume.bytes());
  if (nrrdWrap_va(n, data, type, 3, static_cast<std::size_t>(g.nz), static_cast<std::size_t>(g.nx),
                  static_cast<std::size_t>(g.ny)) != 0) {
    nrrdNix(n);
    throw std::runtime_error(file.string() + ": cannot wrap volume: " + TakeTeemError());
  }
  const double spacings[3] = {g.dz_mm, g.dx_mm, g.dy_mm};
  nrrdAxisInfoSet_nva(n, nrrdAxisInfoSpacing, spacings);
  const char* labels[3] = {"z", "x", "y"};
  nrrdAxisInfoSet_nva(n, nrrdAxisInfoLabel, labels);

  IoStatePtr nio(nrrdIoStateNew());
  nio->encoding = encoding == NrrdEncoding::kGzip ? nrrdEncodingGzip : nrrdEncodingRaw;
  nio->zlibLevel = 1;  // fast; OCT speckle compresses little better at higher levels
  nio->skipFormatURL = 1;
  const int status = nrrdSave(file.c_str(), n, nio.get());
  nrrdNix(n);
  if (status != 0) throw std::runtime_error(file.string() + ": cannot write: " + TakeTeemError());
}

}  // namespace octcal
