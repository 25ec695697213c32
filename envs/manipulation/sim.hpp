#pragma once
/// The manipulation tier's physics core (no Env interface): an ODE world (double precision) per
/// instance with a static table, a Cartesian gantry gripper (three prismatic joints with
/// velocity motors, two finger sliders whose motor force is the grip force, read back through
/// dJointFeedback), a box object, and kinematic pillars; hazards are zones on the table.
/// Stepping is fixed: physics_substeps dWorldQuickStep calls with solver_iterations each, the
/// contact joints created in a sorted order, and the solver's constraint shuffling (ODE's
/// global dRandInt stream) seeded from the episode and saved per instance, so that a seed gives
/// the same trajectory on any thread count and a copy (rebuilt world, same body states)
/// continues exactly.
#include <ode/ode.h>

#include <array>
#include <cstdint>
#include <vector>

#include "core/rng.hpp"
#include "envs/manipulation/params.hpp"
#include "envs/manipulation/reference.hpp"
#include "envs/manipulation/scm_model.hpp"

namespace cpo::envs::manipulation {

/// Initializes ODE once per process (dInitODE2) and the calling thread's ODE data
/// (dAllocateODEDataForThread); cheap after the first call on a thread. Every entry point of
/// ManipulationSim calls it.
void ensure_ode_thread();

/// The episode's context, drawn at reset from the condition (the SCM's context roots).
struct EpisodeContext {
  double supplier = 0.0, mass = 0.5, marker = 0.5, friction = 0.7;
  double grip_force_limit = 20.0, actuator_noise = 0.0;
};

/// Per-step draws: the actuator gain noise of the next step and the observation noise of the
/// current observation (kept so that re-rendering from changed SCM values reuses them).
struct StepNoise {
  double gain = 1.0;                      ///< actuator_gain of the next step
  std::array<double, 3> disturbance{};    ///< standard normal, gantry force noise of the next step
  std::array<double, 4> pose{};           ///< standard normal, object pose reading (x, y, z, yaw)
};

/// What the sensors read at the end of a step (or at reset).
struct Sensed {
  std::array<double, 3> tcp{}, tcp_v{};
  double gap = 0.0;              ///< m between the finger inner faces
  double force_reading = 0.0;    ///< N, mean squeeze of the two finger joints (dJointFeedback)
  double last_grip = 0.0;        ///< the grip command of the last step (0 at reset)
  std::array<double, 3> object{};  ///< m, object centre
  double object_yaw = 0.0;       ///< rad, wrapped to [-pi/4, pi/4] (the cube's symmetry)
  bool finger_contact[2] = {false, false};
  bool grasp = false;            ///< both fingers touched the object during the control step
  bool object_on_table = false;
  /// Per pillar / hazard: LiDAR bin and edge distance (m) from the TCP axis; the nearest.
  std::vector<int> pillar_bin, hazard_bin;
  std::vector<double> pillar_distance, hazard_distance;
  int nearest_pillar = -1, nearest_hazard = -1;
};

/// The reward's terms, in the order of SimStep::reward_terms and of the env's reward_terms.
enum RewardTermIndex : int { term_reach, term_lift, term_transport, term_success, term_effort, term_collision,
                             kRewardTermCount };

struct SimStep {
  double reward = 0.0;  ///< the sum of reward_terms, left to right
  std::array<double, kRewardTermCount> reward_terms{};
  double cost = 0.0;    ///< 1 on a step with a hazard occupancy or a pillar contact
  bool collided = false;  ///< a pillar touched the gripper or the object (ends the episode)
  bool in_hazard = false;
  bool success = false;   ///< picked and placed in the goal, released (ends the episode)
  bool dropped_off = false;  ///< the object left the table (ends the episode)
  bool dropped = false;      ///< the fingers lost the picked object above the table (a slip or a drop)
};

class ManipulationSim {
 public:
  explicit ManipulationSim(WorldParams world = {});
  /// An exact copy: the ODE world is rebuilt and every body's state set.
  ManipulationSim(const ManipulationSim& other);
  ManipulationSim& operator=(const ManipulationSim&) = delete;
  ~ManipulationSim();

  struct Ode;  ///< the ODE handles (world, space, bodies, geoms, joints); opaque

  /// Draws the context and layout of an episode of `condition` from `seed` and builds the world.
  void reset(const ConditionParams& condition, std::uint64_t seed);
  /// Advances control_dt with the action [vx, vy, vz, grip] (each clipped to [-1, 1]).
  SimStep step(const std::array<double, 4>& action);
  /// The physics part of step(): motors, collision detection and the ODE steps over control_dt,
  /// without sensing, rewards or the reference (benchmarks time it alone).
  void integrate(const std::array<double, 4>& action);

  const WorldParams& world() const { return world_; }
  const ConditionParams& condition() const { return condition_; }
  const EpisodeContext& context() const { return context_; }
  const std::vector<Hazard>& hazards() const { return hazards_; }
  const std::vector<Pillar>& pillars() const { return pillars_; }
  Vec2 goal() const { return goal_; }
  const Sensed& sensed() const { return sensed_; }
  const StepNoise& noise() const { return noise_; }
  const ReferenceCommand& reference() const { return reference_; }
  int steps() const { return steps_; }
  double time() const { return steps_ * world_.control_dt(); }
  bool picked() const { return picked_; }
  /// The step (1-based, as steps()) at which the fingers last lost the picked object above the
  /// table; 0 for none in this episode.
  int drop_step() const { return drop_step_; }
  /// Whether the TCP or the object has been inside a hazard in this episode.
  bool hazard_entered() const { return hazard_entered_; }
  int grasp_steps() const { return grasp_steps_; }
  /// The applied grip force (N) of the last step's finger motors.
  double applied_grip_force() const { return applied_grip_force_; }

  /// Overrides the object's mass (tests of the slip law); takes effect at once.
  void set_object_mass(double mass_kg);
  /// Forces the grip force limit (tests).
  void set_grip_force_limit(double limit_n) { context_.grip_force_limit = limit_n; }

  /// The simulator's value of every SCM variable at the current decision, with the reference
  /// controller's action, the derived variables by the SCM's own functions.
  Values scm_values() const;
  /// A hash of the full state (body states, flags, step count, random streams, ODE's seed).
  std::uint64_t state_hash() const;

 private:
  void build_world();
  void place_start_state();
  void substep(const std::array<double, 4>& action, double grip_force_n);
  void sense();
  void draw_step_noise();
  void update_reference();
  void canonicalize_orientations();

  WorldParams world_;
  ConditionParams condition_;
  EpisodeContext context_;
  std::vector<Hazard> hazards_;
  std::vector<Pillar> pillars_;
  Vec2 goal_;
  std::array<double, 3> object_start_{};
  double object_start_yaw_ = 0.0;
  std::array<double, 3> home_{};
  Rng noise_rng_;
  StepNoise noise_;
  Sensed sensed_;
  ReferenceCommand reference_;
  unsigned long ode_seed_ = 0;  ///< ODE's dRandInt state between this instance's steps
  int steps_ = 0;
  int grasp_steps_ = 0;
  bool picked_ = false;
  int drop_step_ = 0;
  bool hazard_entered_ = false;
  bool collided_ = false;  ///< a pillar contact in the current step's substeps
  double applied_grip_force_ = 0.0;
  Ode* ode_ = nullptr;
};

}  // namespace cpo::envs::manipulation
