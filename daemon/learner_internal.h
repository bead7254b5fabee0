// Private to the learning thread's files (learner.h): learner.cpp (the
// thread and its loop), learner_retrain.cpp (one retrain: its job, the
// trainer child, validation, the new version's record) and
// learner_versions.cpp (the versions: load, import, install, roll back,
// list, status). The helpers and the job file they share.
#pragma once

#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "framescope/base/durable_file.h"
#include "framescope/base/human_format.h"
#include "framescope/base/read_file.h"
#include "framescope/valuation/backbone.h"
#include "learner.h"

namespace framescope::daemon {
namespace learner_internal {

using Clock = std::chrono::steady_clock;
using Json = nlohmann::json;

inline constexpr int kTrainerStopped = 75;  // EX_TEMPFAIL: checkpointed, run the same command again

inline std::int64_t UnixMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

inline std::string Fixed3(std::optional<double> v) {
  return v ? FormatFixed(*v, 3) : "none";
}

// Why a head cannot run on the daemon's backbone; empty when it can. The
// head may read another output of the same model than the pooled one (the
// pretrained CenterNet head reads the stride-4 map): whether the model has
// it is checked by loading it (Learner::CheckMapOutput).
inline std::string Mismatch(const learning::BackboneInfo& head,
                            const config::BackboneConfig& daemon, const std::string& models_dir) {
  if (valuation::ResolveModelPath(head.model, models_dir) !=
          valuation::ResolveModelPath(daemon.model, models_dir) ||
      head.input_width != daemon.input_width || head.input_height != daemon.input_height)
    return "it was made for backbone " + head.model + ":" + head.output + " at " +
           std::to_string(head.input_width) + "x" + std::to_string(head.input_height) +
           ", the daemon runs " + daemon.model + ":" + daemon.output + " at " +
           std::to_string(daemon.input_width) + "x" + std::to_string(daemon.input_height);
  return "";
}

// Removes the plain files of `dir` (the training directory is flat).
inline void EmptyDir(const std::string& dir) {
  DIR* d = ::opendir(dir.c_str());
  if (!d) return;
  while (dirent* e = ::readdir(d)) {
    const std::string name = e->d_name;
    if (name != "." && name != "..") ::unlink((dir + "/" + name).c_str());
  }
  ::closedir(d);
}

inline Status MakeDir(const std::string& path) {
  if (::mkdir(path.c_str(), 0750) != 0 && errno != EEXIST)
    return ErrnoStatus("cannot create '" + path + "'", errno);
  return Status::Ok();
}

inline Status FsyncDir(const std::string& path) {
  FS_ASSIGN_OR_RETURN(auto fd, OpenDir(path));
  if (::fsync(fd.get()) != 0) return ErrnoStatus("fsync '" + path + "'", errno);
  return Status::Ok();
}

inline bool Exists(const std::string& path) {
  return ::access(path.c_str(), F_OK) == 0;
}

}  // namespace learner_internal

// job.json: what the retrain in models/training covers.
struct Learner::Job {
  using Json = nlohmann::json;

  int phase = 0;
  std::int64_t after_upload_id = 0, last_upload_id = 0;
  std::int64_t parent = 0;  // the version it warm-starts from; 0: a fresh head
  std::string parent_dir;   // absolute; empty: a fresh head
  std::uint64_t seed = 1;
  int new_frames = 0, replay_frames = 0, validation_frames = 0;

  Json ToJson() const {
    return {{"phase", phase},
            {"after_upload_id", after_upload_id},
            {"last_upload_id", last_upload_id},
            {"parent", parent},
            {"parent_dir", parent_dir},
            {"seed", seed},
            {"new_frames", new_frames},
            {"replay_frames", replay_frames},
            {"validation_frames", validation_frames}};
  }
  static Result<Job> Read(const std::string& path) {
    FS_ASSIGN_OR_RETURN(auto text, ReadFile(path, "job file"));
    const Json j = Json::parse(text, nullptr, false);
    if (!j.is_object()) return Corrupt(path + ": not a JSON object");
    Job job;
    try {
      job.phase = j.at("phase").get<int>();
      job.after_upload_id = j.at("after_upload_id").get<std::int64_t>();
      job.last_upload_id = j.at("last_upload_id").get<std::int64_t>();
      job.parent = j.at("parent").get<std::int64_t>();
      job.parent_dir = j.at("parent_dir").get<std::string>();
      job.seed = j.at("seed").get<std::uint64_t>();
      job.new_frames = j.at("new_frames").get<int>();
      job.replay_frames = j.at("replay_frames").get<int>();
      job.validation_frames = j.at("validation_frames").get<int>();
    } catch (const Json::exception& e) {
      return Corrupt(path + ": " + e.what());
    }
    return job;
  }
};

}  // namespace framescope::daemon
