#include "common/io/dataset.h"

#include <cmath>
#include <fstream>

#include "common/io/input_error.h"

namespace octcal {
namespace {

using nlohmann::json;

[[noreturn]] void Fail(const std::string& where, const std::string& what) { throw InputError(where + ": " + what); }

double Number(const json& object, const char* key, const std::string& where) {
  if (!object.contains(key)) Fail(where, std::string("missing \"") + key + "\"");
  const json& v = object.at(key);
  if (!v.is_number()) Fail(where, std::string("\"") + key + "\" must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) Fail(where, std::string("\"") + key + "\" is not finite");
  return d;
}

template <int N>
Eigen::Matrix<double, N, 1> Vector(const json& object, const char* key, const std::string& where) {
  if (!object.contains(key)) Fail(where, std::string("missing \"") + key + "\"");
  const json& v = object.at(key);
  if (!v.is_array() || v.size() != N) {
    Fail(where, std::string("\"") + key + "\" must be an array of " + std::to_string(N) + " numbers");
  }
  Eigen::Matrix<double, N, 1> out;
  for (int i = 0; i < N; ++i) {
    if (!v[i].is_number() || !std::isfinite(v[i].get<double>())) {
      Fail(where, std::string("\"") + key + "\"[" + std::to_string(i) + "] is not a finite number");
    }
    out[i] = v[i].get<double>();
  }
  return out;
}

json Without(json object, std::initializer_list<const char*> keys) {
  for (const char* k : keys) object.erase(k);
  return object;
}

DatasetFrame ParseFrame(const json& j, const std::string& where, const std::filesystem::path& folder) {
  if (!j.is_object()) Fail(where, "must be an object");
  DatasetFrame frame;
  if (!j.contains("volume") || !j.at("volume").is_string()) {
    Fail(where, "missing string \"volume\"");
  }
  frame.volume = j.at("volume").get<std::string>();
  const bool has_position = j.contains("robot_position_mm");
  const bool has_pose = j.contains("robot_pose");
  if (has_position == has_pose) {
    Fail(where, "needs exactly one of \"robot_position_mm\" and \"robot_pose\"");
  }
  if (has_position) {
    frame.robot_position_mm = Vector<3>(j, "robot_position_mm", where);
  } else {
    const json& pose = j.at("robot_pose");
    const std::string pose_where = where + ".robot_pose";
    if (!pose.is_object()) Fail(pose_where, "must be an object");
    RobotPose p;
    p.position_mm = Vector<3>(pose, "position_mm", pose_where);
    const Eigen::Vector4d q = Vector<4>(pose, "quaternion_wxyz", pose_where);
    if (std::abs(q.norm() - 1.0) > 1e-6) {
      Fail(pose_where, "\"quaternion_wxyz\" has norm " + std::to_string(q.norm()) + ", not a unit quaternion");
    }
    p.rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
    frame.robot_pose = p;
  }
  if (!std::filesystem::is_regular_file(folder / frame.volume)) {
    Fail(where, "volume file " + (folder / frame.volume).string() + " does not exist");
  }
  frame.extra = Without(j, {"volume", "robot_position_mm", "robot_pose"});
  return frame;
}

}  // namespace

bool Dataset::HasPoses() const {
  for (const DatasetFrame& f : frames) {
    if (!f.robot_pose) return false;
  }
  return !frames.empty();
}

json ReadJsonFile(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) Fail(file.string(), "cannot be opened");
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    // parse_error, and out_of_range for a number beyond double (found by fuzz/state_fuzzer).
    Fail(file.string(), std::string("is not valid JSON (") + e.what() + ")");
  }
}

void WriteJsonFile(const json& j, const std::filesystem::path& file) {
  std::ofstream out(file);
  out << j.dump(2) << '\n';
  if (!out) throw std::runtime_error(file.string() + ": cannot be written");
}

FanModel FanModelFromJson(const json& j, const std::string& where) {
  if (!j.is_object()) Fail(where, "distortion must be an object with x_c, z_xc, y_c, z_yc");
  FanModel m{Number(j, "x_c", where), Number(j, "z_xc", where), Number(j, "y_c", where), Number(j, "z_yc", where)};
  std::string error;
  if (!m.IsValid(&error)) Fail(where, error);
  return m;
}

json ToJson(const Eigen::Vector3d& v) { return json{v.x(), v.y(), v.z()}; }

json ToJson(const FanModel& m) { return json{{"x_c", m.x_c}, {"z_xc", m.z_xc}, {"y_c", m.y_c}, {"z_yc", m.z_yc}}; }

FanModel ReadFanModel(const std::filesystem::path& file) {
  const json j = ReadJsonFile(file);
  if (j.is_object() && j.contains("oct") && j.at("oct").is_object() && j.at("oct").contains("distortion")) {
    return FanModelFromJson(j.at("oct").at("distortion"), file.string() + ": oct.distortion");
  }
  return FanModelFromJson(j, file.string());
}

Dataset ReadDataset(const std::filesystem::path& folder) {
  if (!std::filesystem::is_directory(folder)) Fail(folder.string(), "is not a folder");
  const std::filesystem::path file = folder / "dataset.json";
  if (!std::filesystem::is_regular_file(file)) Fail(folder.string(), "has no dataset.json");
  const json j = ReadJsonFile(file);
  const std::string where = file.string();
  if (!j.is_object()) Fail(where, "top level must be an object");

  Dataset dataset;
  dataset.folder = folder;
  if (j.contains("oct")) {
    const json& oct = j.at("oct");
    if (!oct.is_object()) Fail(where, "\"oct\" must be an object");
    if (oct.contains("distortion")) {
      dataset.oct.distortion = FanModelFromJson(oct.at("distortion"), where + ": oct.distortion");
    }
    if (oct.contains("insertion_direction")) {
      const json& d = oct.at("insertion_direction");
      const std::string s = d.is_string() ? d.get<std::string>() : "";
      if (s != "+x" && s != "-x" && s != "+y" && s != "-y") {
        Fail(where, "oct.insertion_direction must be one of \"+x\", \"-x\", \"+y\", \"-y\"");
      }
      dataset.oct.insertion_direction = s;
    }
    if (oct.contains("needle_diameter_mm")) {
      const double d = Number(oct, "needle_diameter_mm", where + ": oct");
      if (d <= 0.0 || d > 5.0) Fail(where, "oct.needle_diameter_mm must be in (0, 5] mm");
      dataset.oct.needle_diameter_mm = d;
    }
    dataset.oct.extra = Without(oct, {"distortion", "insertion_direction", "needle_diameter_mm"});
  }
  if (!j.contains("frames") || !j.at("frames").is_array()) {
    Fail(where, "missing array \"frames\"");
  }
  const json& frames = j.at("frames");
  if (frames.empty()) Fail(where, "\"frames\" is empty");
  for (std::size_t f = 0; f < frames.size(); ++f) {
    dataset.frames.push_back(ParseFrame(frames[f], where + ": frames[" + std::to_string(f) + "]", folder));
  }
  dataset.extra = Without(j, {"oct", "frames"});
  return dataset;
}

void WriteDataset(const Dataset& dataset, const std::filesystem::path& folder) {
  std::filesystem::create_directories(folder);
  json oct = dataset.oct.extra;
  if (dataset.oct.distortion) oct["distortion"] = ToJson(*dataset.oct.distortion);
  if (dataset.oct.insertion_direction) oct["insertion_direction"] = *dataset.oct.insertion_direction;
  oct["needle_diameter_mm"] = dataset.oct.needle_diameter_mm;
  json frames = json::array();
  for (const DatasetFrame& f : dataset.frames) {
    json jf = f.extra;
    jf["volume"] = f.volume;
    if (f.robot_position_mm) {
      jf["robot_position_mm"] = ToJson(*f.robot_position_mm);
    } else if (f.robot_pose) {
      const RobotPose& p = *f.robot_pose;
      jf["robot_pose"] = {{"position_mm", ToJson(p.position_mm)},
                          {"quaternion_wxyz", {p.rotation.w(), p.rotation.x(), p.rotation.y(), p.rotation.z()}}};
    }
    frames.push_back(jf);
  }
  json j = dataset.extra;
  j["oct"] = oct;
  j["frames"] = frames;
  WriteJsonFile(j, folder / "dataset.json");
}

}  // namespace octcal
