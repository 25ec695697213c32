#include "envs/manipulation/reference.hpp"

#include <algorithm>
#include <cmath>

namespace cpo::envs::manipulation {

namespace {

double norm(Vec2 v) { return std::hypot(v.x, v.y); }
Vec2 sub(Vec2 a, Vec2 b) { return {a.x - b.x, a.y - b.y}; }

/// The closest point of the segment a-b to c, as the parameter in [0, 1].
double closest_parameter(Vec2 a, Vec2 b, Vec2 c) {
  const Vec2 d = sub(b, a);
  const double length_sq = d.x * d.x + d.y * d.y;
  if (length_sq <= 0.0) return 0.0;
  return std::clamp(((c.x - a.x) * d.x + (c.y - a.y) * d.y) / length_sq, 0.0, 1.0);
}

void plan_into(Vec2 from, Vec2 to, const std::vector<Hazard>& hazards, double clearance, int depth,
               std::vector<Vec2>& path) {
  // The first hazard the segment cuts (nearest along it); hazards around `from` are ignored.
  int first = -1;
  double first_t = 2.0;
  for (std::size_t i = 0; i < hazards.size(); ++i) {
    const Hazard& h = hazards[i];
    const Vec2 c{h.x, h.y};
    const double r = h.radius + clearance;
    if (norm(sub(from, c)) < r || norm(sub(to, c)) < r) continue;
    const double t = closest_parameter(from, to, c);
    const Vec2 p{from.x + t * (to.x - from.x), from.y + t * (to.y - from.y)};
    if (norm(sub(p, c)) < r && t < first_t) {
      first_t = t;
      first = static_cast<int>(i);
    }
  }
  if (first < 0 || depth >= 3) {
    path.push_back(to);
    return;
  }
  const Hazard& h = hazards[static_cast<std::size_t>(first)];
  const Vec2 c{h.x, h.y};
  const Vec2 p{from.x + first_t * (to.x - from.x), from.y + first_t * (to.y - from.y)};
  Vec2 n = sub(p, c);
  double length = norm(n);
  if (length < 1e-9) {  // through the centre: pass on the side towards the table's centre line
    const Vec2 d = sub(to, from);
    n = {-d.y, d.x};
    if (c.y + n.y > c.y && c.y > 0.0) n = {-n.x, -n.y};
    length = norm(n);
  }
  const double r = (h.radius + clearance) * 1.25;
  const Vec2 via{c.x + n.x / length * r, c.y + n.y / length * r};
  plan_into(from, via, hazards, clearance, depth + 1, path);
  plan_into(via, to, hazards, clearance, depth + 1, path);
}

/// Whether the footprint moving along `path` from `from` at `speed` comes closer to a pillar
/// than `clearance` within the horizon; `blocking` gets the first such pillar's index.
bool pillar_conflict(const ReferenceModel& model, Vec2 from, const std::vector<Vec2>& path, double speed,
                     double time, const std::vector<Pillar>& pillars, double clearance, int& blocking) {
  Vec2 at = from;
  std::size_t leg = 0;
  for (double tau = 0.0; tau <= model.pillar_horizon; tau += model.pillar_dt) {
    for (std::size_t i = 0; i < pillars.size(); ++i) {
      const Pillar& pillar = pillars[i];
      if (std::hypot(at.x - pillar.x, at.y - pillar.y_at(time + tau)) < clearance) {
        blocking = static_cast<int>(i);
        return true;
      }
    }
    double step = speed * model.pillar_dt;
    while (step > 0.0 && leg < path.size()) {
      const Vec2 d = sub(path[leg], at);
      const double left = norm(d);
      if (left <= step) {
        at = path[leg];
        step -= left;
        ++leg;
      } else {
        at = {at.x + d.x / left * step, at.y + d.y / left * step};
        step = 0.0;
      }
    }
  }
  return false;
}

}  // namespace

double Pillar::y_at(double t) const { return amplitude * std::sin(omega * t + phase); }
double Pillar::vy_at(double t) const { return amplitude * omega * std::cos(omega * t + phase); }

const char* phase_name(Phase phase) {
  static constexpr const char* kNames[] = {"approach", "descend", "close",   "squeeze", "lift",
                                           "transport", "place",  "release", "retreat"};
  return kNames[static_cast<int>(phase)];
}

std::vector<Vec2> plan_path(Vec2 from, Vec2 to, const std::vector<Hazard>& hazards, double clearance) {
  std::vector<Vec2> path;
  plan_into(from, to, hazards, clearance, 0, path);
  return path;
}

ReferenceCommand reference_command(const WorldParams& w, const ReferenceModel& m, const SceneView& s) {
  ReferenceCommand out;
  std::array<double, 4>& a = out.action;
  const Vec2 tcp{s.tcp[0], s.tcp[1]};
  const Vec2 object{s.object[0], s.object[1]};
  const double object_bottom = s.object[2] - 0.5 * w.object_size;
  const double z = s.tcp[2];
  const double held = s.grasp ? 1.0 : 0.0;
  // The lift law bounds every upward command while holding.
  const double lift_law = reference_lift(m, w, held, s.tcp_v[2], s.grip_force_limit, s.mass, s.friction);
  const double grip_law = reference_grip(m, w, held, s.grip_force_limit, s.mass, s.friction);
  auto height_command = [&](double target) {
    return std::clamp(m.position_gain * (target - z) / w.max_speed_z, -1.0, 1.0);
  };

  // Planar motion towards `target` along the hazard-free path, ramped by `accel` (m/s^2 per
  // physics step: the velocity motors reach the command in one step), held back for pillars.
  auto planar = [&](Vec2 target, double accel, bool avoid) {
    const double speed = m.cruise * w.max_speed_xy;
    const std::vector<Vec2> path =
        avoid ? plan_path(tcp, target, *s.hazards, w.gripper_radius + m.hazard_margin) : std::vector<Vec2>{target};
    Vec2 next = path.front();
    if (path.size() > 1 && norm(sub(next, tcp)) < m.waypoint_reached) next = path[1];
    const Vec2 d = sub(next, tcp);
    const double distance = norm(d);
    const double final_distance = norm(sub(target, tcp));
    const double wanted = std::min(speed, m.position_gain * final_distance);
    Vec2 desired{0.0, 0.0};
    if (distance > 1e-9) desired = {d.x / distance * wanted / w.max_speed_xy, d.y / distance * wanted / w.max_speed_xy};
    // Wait outside a pillar's line while the path ahead conflicts with it.
    const double clearance = w.pillar_radius + w.gripper_radius + m.pillar_margin;
    int blocking = -1;
    if (avoid && pillar_conflict(m, tcp, path, speed, s.time, *s.pillars, clearance, blocking)) {
      const double v = std::hypot(s.tcp_v[0], s.tcp_v[1]);
      const double decel = accel * w.physics_dt / w.control_dt();
      const double stopping = v * v / (2.0 * decel) + 0.01;
      if (std::abs(tcp.x - (*s.pillars)[static_cast<std::size_t>(blocking)].x) > clearance + stopping) {
        desired = {0.0, 0.0};
        out.waiting = true;
      }
    }
    const Vec2 now{s.tcp_v[0] / w.max_speed_xy, s.tcp_v[1] / w.max_speed_xy};
    Vec2 change = sub(desired, now);
    const double limit = accel * w.physics_dt / w.max_speed_xy;
    const double size = norm(change);
    if (size > limit) change = {change.x / size * limit, change.y / size * limit};
    a[0] = std::clamp(now.x + change.x, -1.0, 1.0);
    a[1] = std::clamp(now.y + change.y, -1.0, 1.0);
  };

  const double goal_error = norm(sub(object, s.goal));
  if (s.grasp && goal_error < 0.5 * w.goal_radius && (s.object_on_table || object_bottom < w.resting_gap)) {
    out.phase = Phase::release;
    a = {0.0, 0.0, 0.0, -1.0};
    return out;
  }
  if (!s.grasp && goal_error < w.goal_radius && s.gap > w.object_size && z > object_bottom) {
    // Released in the goal region: open and rise.
    out.phase = Phase::retreat;
    a = {0.0, 0.0, height_command(m.approach_height), -1.0};
    return out;
  }
  // Not yet seated on the object's faces (the cube is held across its edges): keep closing at
  // full force, which turns it square; if it does not turn, open and grasp again.
  const bool seated = s.gap < w.object_size + m.seat_tolerance;
  if (s.grasp && !seated && object_bottom < w.picked_height && goal_error > m.place_hold) {
    out.phase = Phase::close;
    a = {0.0, 0.0, 0.0, s.grasp_steps < m.seat_steps ? 1.0 : -1.0};
    return out;
  }
  if (s.grasp && s.grasp_steps < m.contact_steps) {
    out.phase = Phase::squeeze;
    a = {0.0, 0.0, 0.0, grip_law};
    return out;
  }
  if (s.grasp) {
    a[3] = grip_law;
    // Lateral accelerations need friction too: keep the total within the grip's capacity.
    const double capacity = 2.0 * s.friction * grip_law * s.grip_force_limit / (s.mass * m.lift_safety);
    const double lateral = capacity > w.gravity ? std::sqrt(capacity * capacity - w.gravity * w.gravity) : 0.0;
    const double carry_accel = std::clamp(lateral, m.accel_min, m.lift_accel);
    // The TCP goes where it puts the object (held off-centre as it was grasped) over the goal.
    const Vec2 target{s.goal.x - (object.x - tcp.x), s.goal.y - (object.y - tcp.y)};
    const double over_goal = goal_error;
    // Placing: aligned over the goal at the travel height, or already lowering it there (the
    // object sways in the grip while it goes down; going back up for every millimetre of it
    // would never end).
    const bool lowering = z < m.travel_height - 0.005;
    const bool placing = over_goal <= m.align_tolerance || (lowering && over_goal <= m.place_hold);
    if (!placing && object_bottom < m.lift_clearance && lowering) {
      out.phase = Phase::lift;
      a[2] = std::min(lift_law, height_command(m.travel_height));
      return out;
    }
    if (!placing) {
      out.phase = Phase::transport;
      planar(target, carry_accel, true);
      a[2] = std::min(lift_law, height_command(m.travel_height));
      return out;
    }
    out.phase = Phase::place;
    planar(target, carry_accel, false);
    a[2] = std::min(lift_law, std::max(-m.place_speed, height_command(m.grasp_height)));
    return out;
  }

  // Not holding: go to the object, open, descend, close.
  a[3] = -1.0;
  const double error = norm(sub(object, tcp));
  const bool low = z < m.grasp_height + 0.01;
  const bool aligned = error < (low ? 2.5 : 1.0) * m.align_tolerance;
  if (!aligned) {
    out.phase = Phase::approach;
    if (z < m.approach_height - 0.01 && error > 0.02) {
      a[2] = height_command(m.approach_height);  // rise clear of the object first
      planar(tcp, m.approach_accel, false);
      return out;
    }
    planar(object, m.approach_accel, true);
    a[2] = height_command(m.approach_height);
    return out;
  }
  planar(object, m.approach_accel, false);
  if (s.gap < w.object_size + m.open_margin && !low) {
    out.phase = Phase::descend;
    a[2] = 0.0;
    return out;
  }
  if (z > m.grasp_height + 0.004) {
    out.phase = Phase::descend;
    a[2] = height_command(m.grasp_height);
    return out;
  }
  out.phase = Phase::close;
  a[2] = 0.0;
  a[3] = 1.0;
  return out;
}

}  // namespace cpo::envs::manipulation
