#include "envs/navigation/observation_edit.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace cpo::envs::navigation {

void edit_observation(const LidarParams& lidar, std::span<const double, kObsSize> obs, const Values& factual,
                      const Values& counterfactual, std::span<double, kObsSize> out) {
  using enum Var;
  std::copy(obs.begin(), obs.end(), out.begin());
  const auto at = [&out](ObsFeature feature) -> double& { return out[static_cast<std::size_t>(obs_index(feature))]; };
  const auto change = [&](Var var) { return counterfactual[var] - factual[var]; };

  at(obs_goal_distance) = std::max(0.0, at(obs_goal_distance) + change(goal_distance));
  at(obs_goal_heading) = std::remainder(at(obs_goal_heading) + change(goal_heading), 2.0 * std::numbers::pi);
  at(obs_linear_velocity) += change(linear_velocity);
  at(obs_angular_velocity) += change(angular_velocity);

  if (const double shift = change(obstacle_clearance); shift != 0.0) {
    for (int s : kFrontSectors) {
      double& sector = out[static_cast<std::size_t>(s)];
      sector = std::clamp(sector + shift, 0.0, lidar.range_max);
    }
  }

  const bool camera_changed = change(person_detected) != 0.0 || change(person_rel_x) != 0.0 ||
                              change(person_rel_y) != 0.0 || change(gesture_reading) != 0.0 ||
                              change(gesture_confidence) != 0.0;
  if (camera_changed) {
    const bool detected = counterfactual[person_detected] > 0.5;
    const int reading = static_cast<int>(std::lround(counterfactual[gesture_reading]));
    at(obs_reading_stop) = reading == gesture_stop ? 1.0 : 0.0;
    at(obs_reading_go) = reading == gesture_go ? 1.0 : 0.0;
    at(obs_gesture_confidence) = std::clamp(counterfactual[gesture_confidence], 0.0, 1.0);
    at(obs_person_detected) = detected ? 1.0 : 0.0;
    at(obs_person_x) = detected ? counterfactual[person_rel_x] : 0.0;
    at(obs_person_y) = detected ? counterfactual[person_rel_y] : 0.0;
  }
}

}  // namespace cpo::envs::navigation
