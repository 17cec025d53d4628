#include "services/recorder/recorder.h"

#include <algorithm>

#include <spdlog/spdlog.h>

#include "services/dds/conversions.h"
#include "services/dds/topic_types.h"

namespace octcal {
namespace {

SessionWriterOptions WriterOptions(const RecorderOptions& o) {
  SessionWriterOptions w;
  w.domain_id = o.node.domain_id;
  w.zstd_level = o.zstd_level;
  return w;
}

}  // namespace

bool RecorderOptions::IsValid(std::string* error) const {
  std::string sub;
  if (!node.IsValid(&sub)) {
  } else if (out.empty()) {
    sub = "no session file to write";
  } else if (!WriterOptions(*this).IsValid(&sub)) {
  } else {
    for (const std::string& t : topics) {
      if (!dds::VisitTopic(t, [](auto, const dds::TopicSpec&) {})) {
        sub = "topic \"" + t + "\" is not one of octcal's: " + dds::TopicNames();
        break;
      }
    }
    if (sub.empty()) return true;
  }
  if (error) *error = sub;
  return false;
}

Recorder::Recorder(const RecorderOptions& options)
    : options_(dds::Validated(options, "recorder")),
      writer_(options.out, WriterOptions(options_)),
      node_(dds::NamedNode(options.node, "octcal recorder", "recorder")) {
  for (const dds::TopicSpec& spec : dds::kAllTopics) {
    const std::string name(spec.name);
    if (!options_.topics.empty() &&
        std::find(options_.topics.begin(), options_.topics.end(), name) == options_.topics.end()) {
      continue;
    }
    if (!options_.volumes && dds::IsVolumeTopic(spec.name)) continue;
    dds::VisitTopic(name, [&](auto tag, const dds::TopicSpec& s) {
      using PubSub = typename decltype(tag)::type;
      readers_.push_back(std::make_shared<dds::Reader<PubSub>>(
          node_, s, [this, s](std::shared_ptr<const typename PubSub::type> sample) {
            try {
              writer_.Append(std::string(s.name), std::string(s.type), dds::NowNs(), sample->header().source_time_ns(),
                             dds::Serialize<PubSub>(*sample));
            } catch (const std::exception& e) {
              spdlog::error("{}", e.what());
              queue_.Stop();  // a recording with holes is worse than a stopped one
            }
          }));
    });
  }
  spdlog::info("recording {} topics to {}", readers_.size(), options_.out);
}

Recorder::~Recorder() {
  readers_.clear();  // no callback may outlive the writer
}

int Recorder::Run() {
  queue_.Run(std::chrono::milliseconds(500), [this] { writer_.Flush(); });
  readers_.clear();
  writer_.Flush();
  spdlog::info("recorded {} samples to {} ({:.1f} MB of CDR stored in {:.1f} MB)", writer_.samples(), options_.out,
               static_cast<double>(writer_.cdr_bytes()) * 1e-6, static_cast<double>(writer_.stored_bytes()) * 1e-6);
  return 0;
}

void Recorder::Stop() { queue_.Stop(); }

}  // namespace octcal
