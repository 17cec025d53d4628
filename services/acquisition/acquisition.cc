#include "services/acquisition/acquisition.h"

#include <sstream>

#include <spdlog/spdlog.h>

#include "common/io/nrrd.h"
#include "common/random/splitmix64.h"
#include "common/simulation/oct_renderer.h"
#include "services/dds/conversions.h"

namespace octcal {

bool AcquisitionOptions::IsValid(std::string* error) const {
  std::ostringstream why;
  std::string sub;
  if (!node.IsValid(&sub)) {
    why << sub;
  } else if (!(slide_tilt_deg >= 0.0 && slide_tilt_deg <= 10.0)) {
    why << "slide tilt " << slide_tilt_deg << "° is outside [0, 10]";
  } else if (!(motion_wait_s > 0.0) || !(subscriber_wait_s > 0.0)) {
    why << "wait times must be positive";
  } else if (volume_readers < 1 || volume_readers > 64) {
    why << "volume readers " << volume_readers << " is outside [1, 64]";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

Acquisition::Acquisition(const AcquisitionOptions& options)
    : options_(dds::Validated(options, "acquisition")),
      node_(dds::NamedNode(options.node, "octcal volume acquisition", "acquisition")),
      volume_writer_(std::make_unique<VolumeWriter>(node_, dds::kVolume)),
      slide_writer_(std::make_unique<VolumeWriter>(node_, dds::kSlide)),
      status_writer_(node_, dds::kAcquisitionStatus),
      motion_reader_(node_, dds::kSimRobotMotion,
                     [this](std::shared_ptr<const msg::SimRobotMotion> m) {
                       queue_.Post([this, m] {
                         const RequestKey key = KeyOf(m->header());
                         if (!served_ok_.count(key)) motions_[key] = *m;  // not a repeat of one used
                       });
                     }),
      request_reader_(node_, dds::kAcquisitionRequest, [this](std::shared_ptr<const msg::AcquisitionRequest> r) {
        const auto received = std::chrono::steady_clock::now();
        queue_.Post([this, r, received] { OnRequest(*r, received); });
      }) {
  if (!options_.dataset.empty()) {
    dataset_ = ReadDataset(options_.dataset);
  } else {
    world_.emplace(options_.world.ToOptions());
  }
}

std::optional<Volume> Acquisition::Take(const msg::AcquisitionRequest& request, std::string* status) {
  const std::uint32_t move = request.header().move_id();
  if (dataset_) {
    if (request.flat_slide()) {
      *status = "a dataset has no flat-slide volumes";
      return std::nullopt;
    }
    if (move >= dataset_->frames.size()) {
      *status = "move " + std::to_string(move) + " is past the dataset's " + std::to_string(dataset_->frames.size()) +
                " frames";
      return std::nullopt;
    }
    return ReadNrrd(dataset_->VolumePath(move));
  }
  const SimulatedWorldOptions& o = world_->options();
  if (request.flat_slide()) {
    Scene scene;
    scene.slide = RandomSlide(o.geometry, o.seed, static_cast<int>(move), options_.slide_tilt_deg).slide;
    return RenderOctVolume(scene, o.geometry, o.distortion, o.realism, MixSeed(o.seed, 5000 + move));
  }
  const auto it = motions_.find(KeyOf(request.header()));
  if (it == motions_.end()) return std::nullopt;  // not yet: the caller waits
  const msg::SimRobotMotion& m = it->second;
  Volume v = world_->Acquire(dds::ToEigen(m.offset_mm()), m.frame_index()).volume;
  motions_.erase(it);
  return v;
}

Acquisition::RequestKey Acquisition::KeyOf(const msg::SampleHeader& header) {
  return {header.run_id(), header.move_id(), header.acquisition_id()};
}

void Acquisition::OnRequest(const msg::AcquisitionRequest& request, std::chrono::steady_clock::time_point received) {
  const RequestKey key = KeyOf(request.header());
  if (const auto it = served_ok_.find(key); it != served_ok_.end()) {
    status_writer_.Write(it->second);  // the robot did not hear it
    return;
  }
  if (!serving_.insert(key).second) return;
  Serve(request, received);
}

void Acquisition::Serve(const msg::AcquisitionRequest& request, std::chrono::steady_clock::time_point received) {
  msg::AcquisitionStatus status;
  status.header(request.header());
  std::string reason;
  std::optional<Volume> volume;
  try {
    volume = Take(request, &reason);
  } catch (const std::exception& e) {
    reason = e.what();
  }
  if (!volume && reason.empty()) {
    // The simulated robot's motion has not arrived yet: try again shortly, up to the limit.
    if (std::chrono::steady_clock::now() - received < std::chrono::duration<double>(options_.motion_wait_s)) {
      queue_.Post([this, request, received] {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        Serve(request, received);
      });
      return;
    }
    reason = "no robot motion for this move";
  }
  std::unique_ptr<VolumeWriter>& writer = request.flat_slide() ? slide_writer_ : volume_writer_;
  const dds::TopicSpec& spec = request.flat_slide() ? dds::kSlide : dds::kVolume;
  if (volume && !WaitForVolumeReaders(*writer, spec)) {
    reason = "no subscriber for " + std::string(spec.name);
    volume.reset();
  }
  std::optional<msg::OctVolume> sample;
  if (volume) {
    try {
      sample = dds::ToMsg(
          std::move(*volume),
          dds::MakeHeader(request.header().run_id(), request.header().move_id(), request.header().acquisition_id()),
          request.flat_slide());
    } catch (const std::invalid_argument& e) {
      reason = e.what();
      volume.reset();
    }
  }
  if (sample) {
    if (WriteOrRenew(&writer, spec, *sample)) {
      status.outcome(msg::ACQUISITION_OK);
    } else {
      reason = std::string(spec.name) + ": the subscribers did not take the volume for " +
               std::to_string(options_.subscriber_wait_s) + " s (its writer was made anew)";
      volume.reset();
    }
  }
  if (!volume) {
    spdlog::warn("run {} move {}: {}", request.header().run_id(), request.header().move_id(), reason);
    status.outcome(msg::ACQUISITION_FAILED);
    status.message(reason);
  }
  status.header().source_time_ns(dds::NowNs());
  const RequestKey key = KeyOf(request.header());
  serving_.erase(key);
  if (volume) {
    if (!served_ok_.empty() && std::get<0>(served_ok_.begin()->first) != std::get<0>(key)) {
      served_ok_.clear();  // a new run
    }
    served_ok_[key] = status;
  }
  status_writer_.Write(status);
}

bool Acquisition::WaitForVolumeReaders(const VolumeWriter& writer, const dds::TopicSpec& spec) {
  const auto wait = std::chrono::milliseconds(static_cast<long>(1000 * options_.subscriber_wait_s));
  if (had_all_readers_.count(&writer)) return writer.WaitForReaders(1, wait, queue_.stop_flag());
  if (writer.WaitForReaders(options_.volume_readers, wait, queue_.stop_flag())) {
    had_all_readers_.insert(&writer);
    return true;
  }
  const int matched = writer.matched_readers();
  if (matched < 1) return false;
  spdlog::warn("{}: {} of the {} readers asked for matched within {} s; writing to those", spec.name, matched,
               options_.volume_readers, options_.subscriber_wait_s);
  had_all_readers_.insert(&writer);
  return true;
}

bool Acquisition::WriteOrRenew(std::unique_ptr<VolumeWriter>* writer, const dds::TopicSpec& spec,
                               msg::OctVolume& sample) {
  // A refused write means the readers' histories are full (the detection is behind): wait for
  // it, which paces the robot, up to the subscriber wait. A reader that leaves (a tip detection
  // killed while it held a volume) leaves its sample unacknowledged in the writer's KEEP_ALL
  // history, and Fast DDS 2.9 keeps refusing writes after the reader is gone: then the writer is
  // made anew at once and the volume written on the new one.
  const auto limit = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(options_.subscriber_wait_s));
  const auto deadline = std::chrono::steady_clock::now() + limit;
  for (int attempt = 0; attempt < 2; ++attempt) {
    const int left_before = (*writer)->readers_left();
    bool reader_left = false;
    const auto give_up = [&] { return reader_left = (*writer)->readers_left() > left_before; };
    if ((*writer)->WriteWithin(sample, deadline - std::chrono::steady_clock::now(), std::chrono::milliseconds(20),
                               queue_.stop_flag(), give_up)) {
      return true;
    }
    if (queue_.stopped()) return false;
    if (reader_left) {
      spdlog::warn("{}: a reader left with a volume unacknowledged; making the writer anew and writing to it",
                   spec.name);
    } else {
      // Watchdog: a reader that stalled holds this writer's history; a new writer starts clean
      // and its readers match it afresh.
      spdlog::error(
          "{}: write refused for {} s with {} reader(s) matched: a reader stalled or died; making the "
          "writer anew",
          spec.name, options_.subscriber_wait_s, (*writer)->matched_readers());
    }
    had_all_readers_.erase(writer->get());
    writer->reset();
    *writer = std::make_unique<VolumeWriter>(node_, spec);
    if (!reader_left || !WaitForVolumeReaders(**writer, spec)) return false;
  }
  return false;
}

int Acquisition::Run() {
  queue_.Run();
  return 0;
}

void Acquisition::Stop() { queue_.Stop(); }

}  // namespace octcal
