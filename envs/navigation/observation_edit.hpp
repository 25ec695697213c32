#pragma once
/// Counterfactual observations from a real observation (docs/deploy.md "Explanations on the
/// robot"): NavigationEnv::observe() re-renders from the simulator's scan record, which a robot
/// does not have. This edits the robot's own observation for a change of the SCM's observed
/// variables instead, so the causal explainer runs on observations alone: the odometry and goal
/// features move by the change of their variable, the five front sectors (±37 degrees, the ones
/// read_observation takes obstacle_clearance from) move by the change of obstacle_clearance
/// (clipped to [0, range_max]), and the camera features are the counterfactual's detection,
/// position, reading and confidence. The person's LiDAR returns stay where they were: sectors do
/// not tell them from static ones. Plain code, no Box2D, no lib/rl.
#include <span>

#include "envs/navigation/features.hpp"
#include "envs/navigation/params.hpp"
#include "envs/navigation/scm_model.hpp"

namespace cpo::envs::navigation {

/// The sectors whose nearest return is obstacle_clearance in read_observation (±37 degrees).
inline constexpr std::array<int, 5> kFrontSectors = {22, 23, 0, 1, 2};

/// Writes into `out` the observation `obs` would have been had the SCM values been
/// `counterfactual` instead of `factual` (the values estimated from `obs`). With counterfactual
/// == factual, out == obs. `out` may alias `obs`.
void edit_observation(const LidarParams& lidar, std::span<const double, kObsSize> obs, const Values& factual,
                      const Values& counterfactual, std::span<double, kObsSize> out);

}  // namespace cpo::envs::navigation
