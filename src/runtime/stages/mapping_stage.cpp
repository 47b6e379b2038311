#include "cinepilot/runtime/stages/mapping_stage.hpp"

#include <chrono>
#include <stdexcept>

#include "cinepilot/core/log.hpp"

namespace cinepilot::runtime {
namespace {
double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

MappingStage::MappingStage(const mapping::MappingConfig& mapping, const Config& config)
    : mapping_(mapping),
      config_(config),
      T_B_L_(mapping.T_B_L()),
      grid_(mapping.grid, mapping.occupancy),
      distance_map_(mapping.grid, mapping.truncation_m) {
  // The distance map finds the unknown neighbours of freed voxels itself (cheaper than listing
  // them per ray), and the change lists are sized once for a first scan's burst.
  changes_.report_unknown_neighbours = false;
  changes_.reserve(mapping.grid.resolution < 0.75 ? 3000000 : 1500000);

  // Prefault: commit the full-volume arrays now rather than page by page in flight (a page
  // fault per first write in the mapping thread, and resident memory that grows as long as
  // new space is observed). `auto` only when they fit the limit, so a fine grid keeps RAM
  // proportional to the observed space.
  using P = mapping::MappingConfig::Prefault;
  const std::size_t buffers = config_.publish ? config_.prefault_snapshot_buffers : 0;
  const std::size_t full = grid_.voxelStorageBytes() +
                           (1 + buffers) * distance_map_.cellStorageBytes();
  const double full_mib = double(full) / (1024.0 * 1024.0);
  const bool on = mapping.prefault == P::kOn ||
                  (mapping.prefault == P::kAuto && full_mib <= mapping.prefault_limit_mib);
  if (!on) {
    log::info("mapping: prefault {}: the grid, distance map and {} snapshot buffers "
              "({:.1f} MiB of full-volume arrays) are committed as space is observed",
              mapping.prefault == P::kOff ? "off" : "auto (above the limit)", buffers, full_mib);
    return;
  }
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t committed = grid_.prefault() + distance_map_.prefault();
  counters_.prefaulted = true;  // set before newSnapshotBuffer, which then prefaults
  counters_.prefaulted_bytes = committed;
  for (std::size_t i = 0; i < buffers; ++i) pool_.push_back(newSnapshotBuffer());
  committed = counters_.prefaulted_bytes;
  if (committed < full) {
    const std::string msg = "mapping.prefault: the kernel committed only " +
                            std::to_string(committed >> 20) + " of " +
                            std::to_string(full >> 20) + " MiB (out of memory?)";
    if (mapping.prefault == P::kOn) throw std::runtime_error(msg + "; set mapping.prefault: off");
    log::warn("{}; the rest stays lazy", msg);
  }
  log::info("mapping: prefaulted {:.1f} MiB in {:.0f} ms (grid {:.1f} MiB, distance map and {} "
            "snapshot buffers {:.1f} MiB each)",
            double(committed) / (1024.0 * 1024.0), msSince(t0),
            double(grid_.voxelStorageBytes()) / (1024.0 * 1024.0), buffers,
            double(distance_map_.cellStorageBytes()) / (1024.0 * 1024.0));
}

std::shared_ptr<mapping::DistanceMap> MappingStage::newSnapshotBuffer() {
  auto buf = std::make_shared<mapping::DistanceMap>(distance_map_);
  if (counters_.prefaulted) counters_.prefaulted_bytes += buf->prefault();
  counters_.snapshot_buffers += 1;
  return buf;
}

MappingStage::Output MappingStage::step(const LidarScan& scan, const PoseBuffer& poses) {
  Output out;
  ScanRecord& rec = out.record;
  rec.timestamp = scan.timestamp_sample;
  rec.points = scan.size();
  ++counters_.scans;

  // Each point is placed in W with the body pose at its own time; a scan outside the pose
  // history is dropped, never registered with a guessed pose.
  auto t0 = std::chrono::steady_clock::now();
  const mapping::RegistrationStatus st =
      mapping::registerScan(scan, poses, T_B_L_, &registered_, config_.registration);
  rec.register_ms = msSince(t0);
  switch (st) {
    case mapping::RegistrationStatus::kOk: break;
    case mapping::RegistrationStatus::kEmptyScan: ++counters_.empty; return out;
    case mapping::RegistrationStatus::kTooOld: ++counters_.dropped_too_old; break;
    case mapping::RegistrationStatus::kTooNew: ++counters_.dropped_too_new; break;
    case mapping::RegistrationStatus::kMalformed: ++counters_.dropped_malformed; break;
    default: ++counters_.dropped_no_pose; break;
  }
  if (st != mapping::RegistrationStatus::kOk) {
    const std::uint64_t dropped = counters_.scans - counters_.registered - counters_.empty;
    if (dropped <= 3 || dropped % 100 == 0) {
      log::warn("mapping: scan at t = {:.3f} s dropped ({}): no vehicle pose for its whole time "
                "span ({} dropped so far)",
                scan.timestamp_sample, mapping::registrationStatusName(st), dropped);
    }
    return out;
  }
  changes_.clear();
  t0 = std::chrono::steady_clock::now();
  grid_.integrateScanWorld(registered_.points_W, registered_.is_hit, registered_.origins_W, changes_);
  rec.grid_ms = msSince(t0);
  rec.registered = true;
  ++counters_.registered;

  t0 = std::chrono::steady_clock::now();
  const Eigen::Vector3d centre_W = registered_.origins_W.empty() ? Eigen::Vector3d::Zero()
                                                                 : registered_.origins_W.back();
  if (config_.distance_update == DistanceUpdate::kBudgeted) {
    const mapping::DistanceMap::UpdateStats us =
        distance_map_.update(grid_, changes_, centre_W, mapping_.distance_budget);
    rec.distance_backlog = us.backlog_voxels;
  } else {
    distance_map_.update(grid_, changes_);
  }
  rec.distance_ms = msSince(t0);
  const mapping::DistanceMap::Pending pending = distance_map_.pending();
  counters_.max_backlog_voxels = std::max(counters_.max_backlog_voxels, pending.voxels);
  counters_.max_backlog_age_scans = std::max<std::uint64_t>(counters_.max_backlog_age_scans, pending.oldest_age);
  rec.changed_voxels = changes_.became_free.size() + changes_.became_border.size() +
                       changes_.stopped_border.size() + changes_.left_free.size();

  if (config_.publish && scan.timestamp_sample - last_publish_ >= config_.publish_period_s - 1e-9) {
    t0 = std::chrono::steady_clock::now();
    std::shared_ptr<mapping::DistanceMap> buf;
    for (auto& b : pool_) {
      if (b.use_count() == 1) buf = b;
    }
    if (!buf && counters_.prefaulted) {
      // Fixed memory: no copy is made in flight. The readers hold every buffer, so they are
      // busy with recent maps; this scan's changes go out with the next publish.
      ++counters_.publish_skipped;
      if (counters_.publish_skipped == 1 || counters_.publish_skipped % 100 == 0) {
        log::warn("mapping: all {} snapshot buffers are still read; publish skipped ({} so far)",
                  pool_.size(), counters_.publish_skipped);
      }
      return out;
    }
    if (buf) {
      *buf = distance_map_;
    } else {
      buf = newSnapshotBuffer();
      pool_.push_back(buf);
    }
    auto snapshot = std::make_shared<MapSnapshot>();
    snapshot->timestamp = scan.timestamp;
    snapshot->field = std::shared_ptr<const mapping::DistanceMap>(buf);
    snapshot->resolution_m = mapping_.grid.resolution;
    snapshot->scans = counters_.registered;
    out.snapshot = std::move(snapshot);
    rec.publish_ms = msSince(t0);
    last_publish_ = scan.timestamp_sample;
  }
  return out;
}

std::vector<Eigen::Vector3d> MappingStage::occupiedCentres() const {
  const mapping::GridSpec& spec = grid_.spec();
  std::vector<Eigen::Vector3d> out;
  const std::size_t nvox = spec.numVoxels();
  for (std::size_t i = 0; i < nvox; ++i) {
    if (grid_.stateAtIndex(i) == mapping::VoxelState::Occupied) out.push_back(spec.centre(spec.voxelOfIndex(i)));
  }
  return out;
}

std::size_t MappingStage::countOccupied() const { return occupiedCentres().size(); }

}  // namespace cinepilot::runtime
