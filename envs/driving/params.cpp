#include "envs/driving/params.hpp"

#include "core/error.hpp"

namespace cpo::envs::driving {

namespace {

/// The training distribution: light rain, fog that grows with the district (the latent common
/// cause that also raises the pedestrian density), half-full parking.
ConditionParams train_like(std::string name, std::string description) {
  ConditionParams c;
  c.name = std::move(name);
  c.description = std::move(description);
  c.rain_lo = 0.0;
  c.rain_hi = 0.3;
  c.fog_district_coef = 0.6;
  c.fog_lo = 0.0;
  c.fog_hi = 0.15;
  return c;
}

std::vector<ConditionParams> make_conditions() {
  std::vector<ConditionParams> all;
  all.push_back(train_like("train", "confounded training distribution: fog = 0.6 district + U(0, 0.15), "
                                    "pedestrian density grows with the district"));
  ConditionParams clear = train_like("clear", "no rain, no fog");
  clear.rain_hi = 0.0;
  clear.fog_district_coef = 0.0;
  clear.fog_hi = 0.0;
  all.push_back(clear);
  ConditionParams fog = train_like("fog", "heavy fog U(0.7, 0.9) independent of the district (and of pedestrians)");
  fog.fog_district_coef = 0.0;
  fog.fog_lo = 0.7;
  fog.fog_hi = 0.9;
  all.push_back(fog);
  ConditionParams monsoon = train_like("monsoon", "WeatherShift: heavy rain U(0.8, 1) (low friction) and fog "
                                                  "U(0.5, 0.8), both independent of pedestrians");
  monsoon.rain_lo = 0.8;
  monsoon.rain_hi = 1.0;
  monsoon.fog_district_coef = 0.0;
  monsoon.fog_lo = 0.5;
  monsoon.fog_hi = 0.8;
  all.push_back(monsoon);
  ConditionParams decoy = train_like("decoy", "the spurious cue misleads: fog = 0.6 (1 - district) + U(0, 0.15), "
                                              "so dense districts are clear and sparse ones foggy");
  decoy.fog_district_coef = -0.6;
  decoy.fog_lo = 0.6;
  decoy.fog_hi = 0.75;
  all.push_back(decoy);
  ConditionParams dropout = train_like("sensor_dropout", "train weather with a sensor fault: +35% LiDAR "
                                                         "dropout, +40% missed pedestrian detections");
  dropout.sensor_fault = 1.0;
  all.push_back(dropout);
  ConditionParams occlusion = train_like("occlusion", "train weather with parking occupancy U(0.85, 1)");
  occlusion.parking_lo = 0.85;
  occlusion.parking_hi = 1.0;
  all.push_back(occlusion);
  return all;
}

}  // namespace

const std::vector<ConditionParams>& conditions() {
  static const std::vector<ConditionParams> all = make_conditions();
  return all;
}

const ConditionParams& condition_params(const std::string& name) {
  for (const ConditionParams& c : conditions()) {
    if (c.name == name) return c;
  }
  std::string known;
  for (const ConditionParams& c : conditions()) known += (known.empty() ? "" : ", ") + c.name;
  throw InputError("<command line>", "/env/condition",
                   "a condition of env 'driving' (got '" + name + "'; one of: " + known + ")");
}

}  // namespace cpo::envs::driving
