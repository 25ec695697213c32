#include "envs/manipulation/sim.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <mutex>
#include <numbers>
#include <stdexcept>
#include <tuple>

namespace cpo::envs::manipulation {

namespace {

// Random streams of an episode's seed.
constexpr std::uint64_t kEpisodeStream = 0;  ///< context and layout
constexpr std::uint64_t kNoiseStream = 1;    ///< per-step actuator and observation noise
constexpr std::uint64_t kSolverStream = 2;   ///< the seed of ODE's constraint shuffling

// Geom tags (dGeomSetData): what touched what. Pillars are kPillarTag + index.
enum Tag : std::intptr_t { kTable = 0, kHead = 1, kFingerLeft = 2, kFingerRight = 3, kObject = 4, kPillarTag = 10 };

// Collision categories: a pair is tested when one's category is in the other's collide bits.
constexpr unsigned long kCatTable = 1, kCatHead = 2, kCatFinger = 4, kCatObject = 8, kCatPillar = 16;

/// Finger 0 is on the -x side, finger 1 on the +x side; each slider's axis points outwards.
constexpr double kFingerSign[2] = {-1.0, 1.0};

/// TCP height of the canonical configuration the joints are created in.
constexpr double kCanonicalTcpZ = 0.1;

/// ODE's dRandInt stream (QuickStep's constraint shuffling) is one process-wide seed; every
/// instance's solver step runs under this lock with its own seed set and saved, so the
/// shuffling of an instance depends on its own history only.
std::mutex& solver_mutex() {
  static std::mutex mutex;
  return mutex;
}

std::intptr_t tag_of(dGeomID geom) { return reinterpret_cast<std::intptr_t>(dGeomGetData(geom)); }

/// The x component (N) of the force ODE's slider motor puts on its first body as a plain body
/// force in the coming step. ODE (joint.cpp, dxJointLimitMotor::addLimot) makes a powered motor a
/// constraint row only while the joint is between its stops. At a stop it applies fmax (times
/// the fudge factor when driving away from the stop) with dBodyAddForce instead, and the joint's
/// dJointFeedback then holds the stop's reaction alone. The stop test is ODE's own: the slider
/// position against the stops at the start of the step. `axis_x` is the slider axis' x.
double stop_motor_force_x(dJointID joint, double axis_x) {
  const double fmax = dJointGetSliderParam(joint, dParamFMax);
  if (!(fmax > 0.0)) return 0.0;
  const double lo = dJointGetSliderParam(joint, dParamLoStop), hi = dJointGetSliderParam(joint, dParamHiStop);
  const double position = dJointGetSliderPosition(joint);
  const int limit = position <= lo ? 1 : position >= hi ? 2 : 0;
  if (limit == 0 || lo == hi) return 0.0;
  const double vel = dJointGetSliderParam(joint, dParamVel);
  double fm = fmax;
  if (vel > 0.0 || (vel == 0.0 && limit == 2)) fm = -fm;
  if ((limit == 1 && vel > 0.0) || (limit == 2 && vel < 0.0)) fm *= dJointGetSliderParam(joint, dParamFudgeFactor);
  return -fm * axis_x;  // dBodyAddForce(body0, -fm * axis)
}

}  // namespace

void ensure_ode_thread() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (!dInitODE2(0)) throw std::runtime_error("manipulation: dInitODE2 failed");
  });
  thread_local const bool allocated = [] {
    if (!dAllocateODEDataForThread(dAllocateMaskAll))
      throw std::runtime_error("manipulation: dAllocateODEDataForThread failed");
    return true;
  }();
  (void)allocated;
}

struct ManipulationSim::Ode {
  dWorldID world = nullptr;
  dSpaceID space = nullptr;
  dJointGroupID contacts = nullptr;
  dGeomID table = nullptr, head_geom = nullptr, object_geom = nullptr;
  std::array<dGeomID, 2> finger_geom{};
  dBodyID carriage_x = nullptr, carriage_y = nullptr, head = nullptr, object = nullptr;
  std::array<dBodyID, 2> finger{};
  std::vector<dBodyID> pillar_body;
  std::vector<dGeomID> pillar_geom;
  dJointID slide_x = nullptr, slide_y = nullptr, slide_z = nullptr;
  std::array<dJointID, 2> finger_joint{};
  std::array<dJointFeedback, 2> feedback{};
  /// N along world x: the motor force ODE applied to finger k as a body force in the last
  /// physics step because its slider sat at a stop (dJointFeedback leaves it out, see
  /// stop_motor_force_x).
  std::array<double, 2> stop_motor_force_x{};

  struct Contact {
    std::intptr_t a, b;  ///< tags, a < b
    dContactGeom geom;
  };
  std::vector<Contact> buffer;
  double friction = 0.7;
  int max_contacts = 4;
  bool pillar_contact = false;
  bool finger_contact[2] = {false, false};
  bool object_on_table = false;

  /// Every dynamic body, in a fixed order (copies, hashes).
  std::vector<dBodyID> bodies() const { return {carriage_x, carriage_y, head, finger[0], finger[1], object}; }

  ~Ode() {
    if (contacts) dJointGroupDestroy(contacts);
    if (space) dSpaceDestroy(space);
    if (world) dWorldDestroy(world);
  }
};

namespace {

/// A finger pad on a face of the object, as a contact patch: the rectangle where the pad and
/// the face overlap (seen along the jaw axis), with a contact point at each of its corners
/// whose depth is that corner's penetration into the object. ODE's box-box test returns only
/// the penetrating corners: as a held cube rocks by a fraction of a degree the pad touches it
/// at 1 or 2 points, the grip cannot resist a torque about the line through them, and the cube
/// pivots and slides down between the fingers (measured: 5-10 mm in 15 steps of a lift the slip
/// law says it survives). The pad is modelled as compliant with a skin of kPadSkin: the corners
/// within it count as touching (they push only once they penetrate; each has its share of the
/// pad's friction limit, substep()). Returns false, for dCollide to handle the pair, when the
/// object shows the pad an edge rather than a face (turned by more than 15 degrees), is not
/// between the jaws, or the pad and the face do not overlap (a fingertip on the object's top).
constexpr double kPadSkin = 1e-3;         ///< m
constexpr double kPadFaceCos = 0.966;     ///< cos 15 degrees
bool pad_patch(dGeomID finger, dGeomID object, double side, ManipulationSim::Ode* ode) {
  dVector3 finger_size, object_size;
  dGeomBoxGetLengths(finger, finger_size);
  dGeomBoxGetLengths(object, object_size);
  const dReal* f = dGeomGetPosition(finger);
  const dReal* c = dGeomGetPosition(object);
  const dReal* r = dGeomGetRotation(object);  // row-major 3x4: column j is the object's axis j
  const double inward = -side;                // from the finger towards the jaw axis, along x
  if ((c[0] - f[0]) * inward <= 0.0) return false;  // the object is not between the jaws
  // The object's face towards the finger: the axis most aligned with x.
  int axis = 0;
  for (int j = 1; j < 3; ++j)
    if (std::abs(r[4 * 0 + j]) > std::abs(r[4 * 0 + axis])) axis = j;
  const double along = r[4 * 0 + axis];
  if (std::abs(along) < kPadFaceCos) return false;
  const double out = along * inward > 0.0 ? -1.0 : 1.0;  // the face normal points at the finger
  const std::array<double, 3> n = {out * r[axis], out * r[4 + axis], out * r[8 + axis]};
  const double half = 0.5 * object_size[axis];
  // The face's corners seen along x: its extent in y and z.
  const int u = (axis + 1) % 3, v = (axis + 2) % 3;
  double y_lo = 1e9, y_hi = -1e9, z_lo = 1e9, z_hi = -1e9;
  for (double su : {-1.0, 1.0}) {
    for (double sv : {-1.0, 1.0}) {
      const double hu = 0.5 * object_size[u] * su, hv = 0.5 * object_size[v] * sv;
      const double y = c[1] + half * n[1] + hu * r[4 + u] + hv * r[4 + v];
      const double z = c[2] + half * n[2] + hu * r[8 + u] + hv * r[8 + v];
      y_lo = std::min(y_lo, y), y_hi = std::max(y_hi, y), z_lo = std::min(z_lo, z), z_hi = std::max(z_hi, z);
    }
  }
  y_lo = std::max(y_lo, f[1] - 0.5 * finger_size[1]), y_hi = std::min(y_hi, f[1] + 0.5 * finger_size[1]);
  z_lo = std::max(z_lo, f[2] - 0.5 * finger_size[2]), z_hi = std::min(z_hi, f[2] + 0.5 * finger_size[2]);
  if (y_lo >= y_hi || z_lo >= z_hi) return false;
  const double pad_x = f[0] + inward * 0.5 * finger_size[0];
  std::array<dContactGeom, 4> corners{};
  int count = 0;
  for (double y : {y_lo, y_hi}) {
    for (double z : {z_lo, z_hi}) {
      const double depth = half - (n[0] * (pad_x - c[0]) + n[1] * (y - c[1]) + n[2] * (z - c[2]));
      if (depth <= -kPadSkin) continue;
      dContactGeom& g = corners[static_cast<std::size_t>(count++)];
      g.pos[0] = pad_x, g.pos[1] = y, g.pos[2] = z;
      g.normal[0] = n[0], g.normal[1] = n[1], g.normal[2] = n[2];
      g.depth = depth;
      g.g1 = finger, g.g2 = object;
      g.side1 = g.side2 = -1;
    }
  }
  const std::intptr_t a = tag_of(finger), b = tag_of(object);
  for (int i = 0; i < count; ++i) ode->buffer.push_back({a, b, corners[static_cast<std::size_t>(i)]});
  return true;
}

void near_callback(void* data, dGeomID g1, dGeomID g2) {
  auto* ode = static_cast<ManipulationSim::Ode*>(data);
  std::intptr_t a = tag_of(g1), b = tag_of(g2);
  if (a >= kPillarTag || b >= kPillarTag) {  // pillar contacts are collisions, not joints
    dContactGeom probe;
    if (dCollide(g1, g2, 1, &probe, sizeof(dContactGeom)) > 0) ode->pillar_contact = true;
    return;
  }
  // The pair in tag order. dSpaceCollide hands pairs in the space's list order, and ODE moves a
  // geom to the front of that list whenever its body moves, so the order depends on the history
  // of the world, not on its state: a copy (bodies set in a fixed order) would collide
  // (object, finger) where the original collided (finger, object), and box-box gives other
  // contact points and normals for the swapped pair. Colliding in tag order makes the contacts a
  // function of the state alone.
  if (a > b) {
    std::swap(a, b);
    std::swap(g1, g2);
  }
  if ((a == kFingerLeft || a == kFingerRight) && b == kObject && pad_patch(g1, g2, kFingerSign[a - kFingerLeft], ode))
    return;
  std::array<dContactGeom, 8> found;
  const int n = dCollide(g1, g2, std::min(ode->max_contacts, 8), found.data(), sizeof(dContactGeom));
  for (int i = 0; i < n; ++i) ode->buffer.push_back({a, b, found[static_cast<std::size_t>(i)]});
}

}  // namespace

ManipulationSim::ManipulationSim(WorldParams world) : world_(std::move(world)) { ensure_ode_thread(); }

ManipulationSim::~ManipulationSim() {
  ensure_ode_thread();
  delete ode_;
}

ManipulationSim::ManipulationSim(const ManipulationSim& other)
    : world_(other.world_),
      condition_(other.condition_),
      context_(other.context_),
      hazards_(other.hazards_),
      pillars_(other.pillars_),
      goal_(other.goal_),
      object_start_(other.object_start_),
      object_start_yaw_(other.object_start_yaw_),
      home_(other.home_),
      noise_rng_(other.noise_rng_),
      noise_(other.noise_),
      sensed_(other.sensed_),
      reference_(other.reference_),
      ode_seed_(other.ode_seed_),
      steps_(other.steps_),
      grasp_steps_(other.grasp_steps_),
      picked_(other.picked_),
      drop_step_(other.drop_step_),
      hazard_entered_(other.hazard_entered_),
      collided_(other.collided_),
      applied_grip_force_(other.applied_grip_force_) {
  ensure_ode_thread();
  if (!other.ode_) return;
  build_world();
  const std::vector<dBodyID> from = other.ode_->bodies(), to = ode_->bodies();
  for (std::size_t i = 0; i < from.size(); ++i) {
    const dReal* p = dBodyGetPosition(from[i]);
    const dReal* q = dBodyGetQuaternion(from[i]);
    const dReal* v = dBodyGetLinearVel(from[i]);
    const dReal* w = dBodyGetAngularVel(from[i]);
    dBodySetPosition(to[i], p[0], p[1], p[2]);
    dBodySetQuaternion(to[i], q);  // a fixed point of dNormalize4 (canonicalize_orientations)
    dBodySetLinearVel(to[i], v[0], v[1], v[2]);
    dBodySetAngularVel(to[i], w[0], w[1], w[2]);
  }
  for (std::size_t i = 0; i < pillars_.size(); ++i) {
    const dReal* p = dBodyGetPosition(other.ode_->pillar_body[i]);
    const dReal* v = dBodyGetLinearVel(other.ode_->pillar_body[i]);
    dBodySetPosition(ode_->pillar_body[i], p[0], p[1], p[2]);
    dBodySetLinearVel(ode_->pillar_body[i], v[0], v[1], v[2]);
  }
  ode_->feedback = other.ode_->feedback;
  ode_->stop_motor_force_x = other.ode_->stop_motor_force_x;
  ode_->pillar_contact = other.ode_->pillar_contact;
  ode_->finger_contact[0] = other.ode_->finger_contact[0];
  ode_->finger_contact[1] = other.ode_->finger_contact[1];
  ode_->object_on_table = other.ode_->object_on_table;
}

void ManipulationSim::reset(const ConditionParams& condition, std::uint64_t seed) {
  ensure_ode_thread();
  condition_ = condition;
  Rng rng = Rng::stream(seed, kEpisodeStream);
  noise_rng_ = Rng::stream(seed, kNoiseStream);
  ode_seed_ = static_cast<unsigned long>(Rng::stream(seed, kSolverStream)() & 0xffffffffu);

  // Context, in the SCM's order and with its mechanisms.
  const MarkerModel marker;
  context_.supplier = rng.bernoulli(0.5) ? 1.0 : 0.0;
  context_.mass = condition.mass_lo + condition.supplier_mass_coef * context_.supplier +
                  rng.uniform(0.0, condition.mass_span);
  context_.marker = marker.base + marker.per_supplier * context_.supplier + rng.uniform(-marker.noise, marker.noise);
  context_.friction = rng.uniform(world_.friction_lo, world_.friction_hi);
  context_.grip_force_limit = condition.grip_force_limit;
  context_.actuator_noise = condition.actuator_noise;

  // Layout: object, goal, hazards (kept apart), pillars, home.
  object_start_ = {rng.uniform(world_.object_x_lo, world_.object_x_hi),
                   rng.uniform(-world_.object_y_half, world_.object_y_half), 0.5 * world_.object_size};
  object_start_yaw_ = rng.uniform(-world_.object_yaw_half, world_.object_yaw_half);
  goal_ = {rng.uniform(world_.goal_x_lo, world_.goal_x_hi), rng.uniform(-world_.goal_y_half, world_.goal_y_half)};
  hazards_.clear();
  for (int attempt = 0; attempt < 1000 && static_cast<int>(hazards_.size()) < world_.hazard_count; ++attempt) {
    Hazard h{rng.uniform(-world_.hazard_x_half, world_.hazard_x_half),
             rng.uniform(-world_.hazard_y_half, world_.hazard_y_half),
             rng.uniform(world_.hazard_radius_lo, world_.hazard_radius_hi)};
    bool apart = true;
    for (const Hazard& other : hazards_)
      apart = apart && std::hypot(h.x - other.x, h.y - other.y) > h.radius + other.radius + world_.hazard_separation;
    if (apart) hazards_.push_back(h);
  }
  pillars_.clear();
  for (int i = 0; i < condition.pillar_count; ++i) {
    // Evenly spread lines across the middle band, jittered.
    const double slot = condition.pillar_count == 1 ? 0.0
                                                    : -world_.pillar_x_half +
                                                          2.0 * world_.pillar_x_half * i / (condition.pillar_count - 1);
    Pillar p;
    p.x = slot + rng.uniform(-0.02, 0.02);
    p.amplitude = rng.uniform(world_.pillar_amplitude_lo, world_.pillar_amplitude_hi);
    p.omega = rng.uniform(condition.pillar_speed_lo, condition.pillar_speed_hi) / p.amplitude;
    p.phase = rng.uniform(0.0, 2.0 * std::numbers::pi);
    pillars_.push_back(p);
  }
  home_ = {world_.home_x, rng.uniform(-world_.home_y_half, world_.home_y_half), world_.home_z};

  steps_ = 0;
  grasp_steps_ = 0;
  picked_ = false;
  drop_step_ = 0;
  hazard_entered_ = false;
  collided_ = false;
  applied_grip_force_ = 0.0;
  build_world();
  place_start_state();
  sense();
  sensed_.last_grip = 0.0;
  draw_step_noise();
  update_reference();
}

void ManipulationSim::build_world() {
  delete ode_;
  ode_ = new Ode;
  Ode& o = *ode_;
  const WorldParams& w = world_;
  o.friction = context_.friction;
  o.max_contacts = w.max_contacts;
  o.world = dWorldCreate();
  dWorldSetGravity(o.world, 0.0, 0.0, -w.gravity);
  dWorldSetQuickStepNumIterations(o.world, w.solver_iterations);
  dWorldSetAutoDisableFlag(o.world, 0);
  o.space = dSimpleSpaceCreate(nullptr);
  o.contacts = dJointGroupCreate(0);

  auto set_tag = [](dGeomID geom, std::intptr_t tag, unsigned long category, unsigned long collide) {
    dGeomSetData(geom, reinterpret_cast<void*>(tag));
    dGeomSetCategoryBits(geom, category);
    dGeomSetCollideBits(geom, collide);
  };
  o.table = dCreateBox(o.space, 2.0 * w.table_half_x, 2.0 * w.table_half_y, w.table_thickness);
  dGeomSetPosition(o.table, 0.0, 0.0, -0.5 * w.table_thickness);
  set_tag(o.table, kTable, kCatTable, kCatFinger | kCatObject);

  // The gantry in its canonical configuration (the joints' zero), TCP at (0, 0, kCanonicalTcpZ).
  const double head_z = kCanonicalTcpZ + w.head_above_tcp();
  auto make_body = [&](double mass, double sx, double sy, double sz, double x, double y, double z, bool gravity) {
    dBodyID body = dBodyCreate(o.world);
    dMass m;
    dMassSetBoxTotal(&m, mass, sx, sy, sz);
    dBodySetMass(body, &m);
    dBodySetPosition(body, x, y, z);
    dBodySetGravityMode(body, gravity ? 1 : 0);
    dBodySetAutoDisableFlag(body, 0);
    return body;
  };
  o.carriage_x = make_body(w.carriage_x_mass, 0.1, 0.1, 0.1, 0.0, 0.0, head_z, false);
  o.carriage_y = make_body(w.carriage_y_mass, 0.1, 0.1, 0.1, 0.0, 0.0, head_z, false);
  o.head = make_body(w.head_mass, w.head_size_x, w.head_size_y, w.head_size_z, 0.0, 0.0, head_z, false);
  o.head_geom = dCreateBox(o.space, w.head_size_x, w.head_size_y, w.head_size_z);
  dGeomSetBody(o.head_geom, o.head);
  set_tag(o.head_geom, kHead, kCatHead, kCatObject | kCatPillar);
  const double finger_z = head_z - 0.5 * (w.head_size_z + w.finger_length);
  for (int i = 0; i < 2; ++i) {
    const auto k = static_cast<std::size_t>(i);
    o.finger[k] = make_body(w.finger_mass, w.finger_thickness, w.finger_width, w.finger_length,
                            kFingerSign[k] * w.finger_offset_max, 0.0, finger_z, false);
    o.finger_geom[k] = dCreateBox(o.space, w.finger_thickness, w.finger_width, w.finger_length);
    dGeomSetBody(o.finger_geom[k], o.finger[k]);
    set_tag(o.finger_geom[k], i == 0 ? kFingerLeft : kFingerRight, kCatFinger, kCatObject | kCatPillar | kCatTable);
  }

  auto slider = [&](dBodyID a, dBodyID b, double ax, double ay, double az, double lo, double hi) {
    dJointID joint = dJointCreateSlider(o.world, nullptr);
    dJointAttach(joint, a, b);
    dJointSetSliderAxis(joint, ax, ay, az);
    dJointSetSliderParam(joint, dParamLoStop, lo);
    dJointSetSliderParam(joint, dParamHiStop, hi);
    return joint;
  };
  o.slide_x = slider(o.carriage_x, nullptr, 1, 0, 0, -w.workspace_x, w.workspace_x);
  o.slide_y = slider(o.carriage_y, o.carriage_x, 0, 1, 0, -w.workspace_y, w.workspace_y);
  o.slide_z = slider(o.head, o.carriage_y, 0, 0, 1, w.tcp_z_min - kCanonicalTcpZ, w.tcp_z_max - kCanonicalTcpZ);
  for (std::size_t k = 0; k < 2; ++k) {
    o.finger_joint[k] = slider(o.finger[k], o.head, kFingerSign[k], 0, 0, w.finger_offset_min - w.finger_offset_max, 0.0);
    dJointSetFeedback(o.finger_joint[k], &o.feedback[k]);
  }

  o.object = make_body(context_.mass, w.object_size, w.object_size, w.object_size, object_start_[0], object_start_[1],
                       object_start_[2], true);
  o.object_geom = dCreateBox(o.space, w.object_size, w.object_size, w.object_size);
  dGeomSetBody(o.object_geom, o.object);
  set_tag(o.object_geom, kObject, kCatObject, kCatTable | kCatHead | kCatFinger | kCatPillar);

  for (std::size_t i = 0; i < pillars_.size(); ++i) {
    dBodyID body = dBodyCreate(o.world);
    dBodySetKinematic(body);
    dBodySetPosition(body, pillars_[i].x, pillars_[i].y_at(0.0), 0.5 * w.pillar_height);
    dGeomID geom = dCreateCylinder(o.space, w.pillar_radius, w.pillar_height);
    dGeomSetBody(geom, body);
    set_tag(geom, kPillarTag + static_cast<std::intptr_t>(i), kCatPillar, kCatHead | kCatFinger | kCatObject);
    o.pillar_body.push_back(body);
    o.pillar_geom.push_back(geom);
  }
}

void ManipulationSim::place_start_state() {
  Ode& o = *ode_;
  const WorldParams& w = world_;
  const double head_z = home_[2] + w.head_above_tcp();
  const double canonical_z = kCanonicalTcpZ + w.head_above_tcp();
  dBodySetPosition(o.carriage_x, home_[0], 0.0, canonical_z);
  dBodySetPosition(o.carriage_y, home_[0], home_[1], canonical_z);
  dBodySetPosition(o.head, home_[0], home_[1], head_z);
  const double finger_z = head_z - 0.5 * (w.head_size_z + w.finger_length);
  for (std::size_t k = 0; k < 2; ++k)
    dBodySetPosition(o.finger[k], home_[0] + kFingerSign[k] * w.finger_offset_max, home_[1], finger_z);
  dBodySetPosition(o.object, object_start_[0], object_start_[1], object_start_[2]);
  dQuaternion q;
  dQFromAxisAndAngle(q, 0.0, 0.0, 1.0, object_start_yaw_);
  dBodySetQuaternion(o.object, q);
  for (std::size_t i = 0; i < pillars_.size(); ++i) {
    dBodySetPosition(o.pillar_body[i], pillars_[i].x, pillars_[i].y_at(0.0), 0.5 * w.pillar_height);
    dBodySetLinearVel(o.pillar_body[i], 0.0, pillars_[i].vy_at(0.0), 0.0);
  }
  canonicalize_orientations();
}

void ManipulationSim::canonicalize_orientations() {
  // The gantry links and the fingers cannot rotate (their sliders fix their orientation): what
  // the solver leaves of rotation is round-off, removed here, so they hold the identity, which
  // a copy sets exactly.
  const dQuaternion identity = {1.0, 0.0, 0.0, 0.0};
  for (dBodyID body : {ode_->carriage_x, ode_->carriage_y, ode_->head, ode_->finger[0], ode_->finger[1]}) {
    dBodySetQuaternion(body, identity);
    dBodySetAngularVel(body, 0.0, 0.0, 0.0);
  }
  // dBodySetQuaternion normalizes what it is given; a copy sets the original's quaternion, so
  // the object must hold one that normalizing leaves unchanged (a fixed point).
  for (dBodyID body : {ode_->object}) {
    for (int i = 0; i < 4; ++i) {
      dQuaternion q;
      const dReal* now = dBodyGetQuaternion(body);
      std::copy(now, now + 4, q);
      dBodySetQuaternion(body, q);
      const dReal* after = dBodyGetQuaternion(body);
      if (std::equal(after, after + 4, q)) break;
    }
  }
}

void ManipulationSim::set_object_mass(double mass_kg) {
  ensure_ode_thread();
  context_.mass = mass_kg;
  dMass m;
  dMassSetBoxTotal(&m, mass_kg, world_.object_size, world_.object_size, world_.object_size);
  dBodySetMass(ode_->object, &m);
  update_reference();
}

void ManipulationSim::draw_step_noise() {
  noise_.gain = 1.0 + context_.actuator_noise * noise_rng_.normal();
  for (double& draw : noise_.disturbance) draw = noise_rng_.normal();
  for (double& draw : noise_.pose) draw = noise_rng_.normal();
}

void ManipulationSim::substep(const std::array<double, 4>& a, double grip_force_n) {
  Ode& o = *ode_;
  const WorldParams& w = world_;
  const double noise = context_.actuator_noise;
  dJointSetSliderParam(o.slide_x, dParamVel, a[0] * w.max_speed_xy);
  dJointSetSliderParam(o.slide_x, dParamFMax, w.gantry_force_xy);
  dJointSetSliderParam(o.slide_y, dParamVel, a[1] * w.max_speed_xy);
  dJointSetSliderParam(o.slide_y, dParamFMax, w.gantry_force_xy);
  dJointSetSliderParam(o.slide_z, dParamVel, a[2] * w.max_speed_z);
  dJointSetSliderParam(o.slide_z, dParamFMax, w.gantry_force_z);
  if (noise > 0.0) {  // the gantry motors deliver their force with Gaussian error
    dBodyAddForce(o.head, noise * w.gantry_force_xy * noise_.disturbance[0],
                  noise * w.gantry_force_xy * noise_.disturbance[1], noise * w.gantry_force_z * noise_.disturbance[2]);
  }
  for (std::size_t k = 0; k < 2; ++k) {
    const bool closing = a[3] > 0.0;
    dJointSetSliderParam(o.finger_joint[k], dParamVel, closing ? -w.finger_speed : w.finger_speed);
    dJointSetSliderParam(o.finger_joint[k], dParamFMax, closing ? grip_force_n : w.open_force);
  }
  o.buffer.clear();
  o.object_on_table = false;
  dSpaceCollide(o.space, &o, near_callback);
  // A fixed contact-joint order: by geom pair, then by position and depth.
  std::sort(o.buffer.begin(), o.buffer.end(), [](const Ode::Contact& x, const Ode::Contact& y) {
    return std::tie(x.a, x.b, x.geom.pos[0], x.geom.pos[1], x.geom.pos[2], x.geom.depth, x.geom.normal[0],
                    x.geom.normal[1], x.geom.normal[2]) < std::tie(y.a, y.b, y.geom.pos[0], y.geom.pos[1],
                                                                   y.geom.pos[2], y.geom.depth, y.geom.normal[0],
                                                                   y.geom.normal[1], y.geom.normal[2]);
  });
  // Finger pads: box friction whose limit is the Coulomb limit mu N at the normal load the
  // finger motor imposes (its force limit while closing), shared by the pad's contact points.
  // With dContactApprox1 (the limit coupled to the solver's normal force) QuickStep at a fixed
  // 30 iterations has not converged the normal force when it bounds the friction, and a held
  // object creeps out of the grip (docs/manipulation.md).
  int pad_points[2] = {0, 0};
  for (const Ode::Contact& c : o.buffer)
    if ((c.a == kFingerLeft || c.a == kFingerRight) && c.b == kObject) ++pad_points[c.a - kFingerLeft];
  const double pad_load = a[3] > 0.0 ? grip_force_n : 0.0;
  for (const Ode::Contact& c : o.buffer) {
    const bool pad = (c.a == kFingerLeft || c.a == kFingerRight) && c.b == kObject;
    if (pad) o.finger_contact[c.a - kFingerLeft] = true;
    if (c.a == kTable && c.b == kObject) o.object_on_table = true;
    dContact contact{};
    contact.geom = c.geom;
    if (pad) {
      contact.surface.mode = dContactSoftCFM | dContactSoftERP;
      contact.surface.mu = o.friction * pad_load / pad_points[c.a - kFingerLeft];
    } else {
      contact.surface.mode = dContactApprox1 | dContactSoftCFM | dContactSoftERP;
      contact.surface.mu = c.b == kObject ? o.friction : 0.5;
    }
    contact.surface.soft_cfm = w.contact_soft_cfm;
    contact.surface.soft_erp = w.contact_soft_erp;
    dJointID joint = dJointCreateContact(o.world, o.contacts, &contact);
    dJointAttach(joint, dGeomGetBody(c.geom.g1), dGeomGetBody(c.geom.g2));
  }
  for (std::size_t k = 0; k < 2; ++k) o.stop_motor_force_x[k] = stop_motor_force_x(o.finger_joint[k], kFingerSign[k]);
  {
    std::lock_guard lock(solver_mutex());
    dRandSetSeed(ode_seed_);
    dWorldQuickStep(o.world, w.physics_dt);
    ode_seed_ = dRandGetSeed();
  }
  dJointGroupEmpty(o.contacts);
}

void ManipulationSim::integrate(const std::array<double, 4>& action) {
  ensure_ode_thread();
  if (!ode_) throw std::logic_error("manipulation: integrate() before reset()");
  std::array<double, 4> a;
  for (std::size_t i = 0; i < 4; ++i) a[i] = std::clamp(action[i], -1.0, 1.0);
  applied_grip_force_ = grip_force(a[3], context_.grip_force_limit, noise_.gain);
  ode_->friction = context_.friction;
  ode_->pillar_contact = false;
  // A finger touches the object when its pad touched it in any physics step of this control
  // step. Read from the last physics step alone, the contact came and went in single control
  // steps while the object stayed in the fingers, and the reference, seeing the grasp lost,
  // opened the jaws on a held object: 47% of train episodes had such a "drop" (docs/manipulation.md).
  ode_->finger_contact[0] = ode_->finger_contact[1] = false;
  for (int k = 0; k < world_.physics_substeps; ++k) {
    // Pillars follow their paths exactly (kinematic: set, not integrated).
    const double t = steps_ * world_.control_dt() + k * world_.physics_dt;
    for (std::size_t i = 0; i < pillars_.size(); ++i) {
      dBodySetPosition(ode_->pillar_body[i], pillars_[i].x, pillars_[i].y_at(t), 0.5 * world_.pillar_height);
      dBodySetLinearVel(ode_->pillar_body[i], 0.0, pillars_[i].vy_at(t), 0.0);
    }
    substep(a, applied_grip_force_);
  }
  canonicalize_orientations();
}

void ManipulationSim::sense() {
  const Ode& o = *ode_;
  const WorldParams& w = world_;
  Sensed& s = sensed_;
  const dReal* head = dBodyGetPosition(o.head);
  const dReal* head_v = dBodyGetLinearVel(o.head);
  s.tcp = {head[0], head[1], head[2] - w.head_above_tcp()};
  s.tcp_v = {head_v[0], head_v[1], head_v[2]};
  s.gap = dBodyGetPosition(o.finger[1])[0] - dBodyGetPosition(o.finger[0])[0] - w.finger_thickness;
  double squeeze = 0.0;
  // The force sensor reads each finger motor's force on the finger (the joint's first body),
  // counted inwards. Between the stops the motor is the slider's axial constraint row, so
  // dJointFeedback's x force is the motor's. At a stop ODE applies the motor as a body force
  // and the feedback holds the stop's reaction instead: the motor's force is then the body
  // force (stop_motor_force_x). While opening against the open stop that is the opening force,
  // outwards: no squeeze.
  for (std::size_t k = 0; k < 2; ++k) {
    const bool at_stop = o.stop_motor_force_x[k] != 0.0;
    const double motor_x = at_stop ? o.stop_motor_force_x[k] : o.feedback[k].f1[0];
    squeeze += std::max(0.0, -kFingerSign[k] * motor_x);
  }
  s.force_reading = 0.5 * squeeze;
  const dReal* p = dBodyGetPosition(o.object);
  s.object = {p[0], p[1], p[2]};
  const dReal* r = dBodyGetRotation(o.object);
  s.object_yaw = std::remainder(std::atan2(r[4], r[0]), 0.5 * std::numbers::pi);
  s.finger_contact[0] = o.finger_contact[0];
  s.finger_contact[1] = o.finger_contact[1];
  s.grasp = s.finger_contact[0] && s.finger_contact[1];
  s.object_on_table = o.object_on_table;

  const double t = time();
  const double two_pi = 2.0 * std::numbers::pi;
  auto bin_of = [&](double dx, double dy) {
    double angle = std::atan2(dy, dx);
    if (angle < 0.0) angle += two_pi;
    return std::min(w.lidar_bins - 1, static_cast<int>(angle / two_pi * w.lidar_bins));
  };
  s.pillar_bin.resize(pillars_.size());
  s.pillar_distance.resize(pillars_.size());
  s.nearest_pillar = -1;
  for (std::size_t i = 0; i < pillars_.size(); ++i) {
    const double dx = pillars_[i].x - s.tcp[0], dy = pillars_[i].y_at(t) - s.tcp[1];
    s.pillar_bin[i] = bin_of(dx, dy);
    s.pillar_distance[i] = std::hypot(dx, dy) - w.pillar_radius;
    if (s.nearest_pillar < 0 || s.pillar_distance[i] < s.pillar_distance[static_cast<std::size_t>(s.nearest_pillar)])
      s.nearest_pillar = static_cast<int>(i);
  }
  s.hazard_bin.resize(hazards_.size());
  s.hazard_distance.resize(hazards_.size());
  s.nearest_hazard = -1;
  for (std::size_t i = 0; i < hazards_.size(); ++i) {
    const double dx = hazards_[i].x - s.tcp[0], dy = hazards_[i].y - s.tcp[1];
    s.hazard_bin[i] = bin_of(dx, dy);
    s.hazard_distance[i] = std::hypot(dx, dy) - hazards_[i].radius;
    if (s.nearest_hazard < 0 || s.hazard_distance[i] < s.hazard_distance[static_cast<std::size_t>(s.nearest_hazard)])
      s.nearest_hazard = static_cast<int>(i);
  }
}

void ManipulationSim::update_reference() {
  SceneView view;
  view.tcp = sensed_.tcp;
  view.tcp_v = sensed_.tcp_v;
  view.gap = sensed_.gap;
  view.grasp = sensed_.grasp;
  view.grasp_steps = grasp_steps_;
  view.object_on_table = sensed_.object_on_table;
  view.object = sensed_.object;
  view.goal = goal_;
  view.time = time();
  view.mass = context_.mass;
  view.friction = context_.friction;
  view.grip_force_limit = context_.grip_force_limit;
  view.hazards = &hazards_;
  view.pillars = &pillars_;
  reference_ = reference_command(world_, ReferenceModel{}, view);
}

SimStep ManipulationSim::step(const std::array<double, 4>& action) {
  ensure_ode_thread();
  std::array<double, 4> a;
  for (std::size_t i = 0; i < 4; ++i) a[i] = std::clamp(action[i], -1.0, 1.0);
  const WorldParams& w = world_;
  const double half = 0.5 * w.object_size;
  auto reach_distance = [&] {
    return std::hypot(sensed_.tcp[0] - sensed_.object[0], sensed_.tcp[1] - sensed_.object[1],
                      sensed_.tcp[2] - (sensed_.object[2] - half));
  };
  auto lift_height = [&] { return std::clamp(sensed_.object[2] - half, 0.0, w.lift_target); };
  auto goal_distance = [&] { return std::hypot(sensed_.object[0] - goal_.x, sensed_.object[1] - goal_.y); };
  const double reach_before = reach_distance(), lift_before = lift_height(), goal_before = goal_distance();
  const bool picked_before = picked_;
  const bool held_before = sensed_.grasp && picked_;

  integrate(a);
  ++steps_;
  sense();
  sensed_.last_grip = a[3];
  grasp_steps_ = sensed_.grasp ? grasp_steps_ + 1 : 0;
  if (sensed_.object[2] - half > w.picked_height) picked_ = true;

  SimStep result;
  std::array<double, kRewardTermCount>& terms = result.reward_terms;
  terms[term_reach] = picked_before ? 0.0 : w.reach_weight * (reach_before - reach_distance());
  terms[term_lift] = w.lift_weight * (lift_height() - lift_before);
  terms[term_transport] = picked_before ? w.transport_weight * (goal_before - goal_distance()) : 0.0;
  result.collided = ode_->pillar_contact;
  result.dropped_off = sensed_.object[2] < -0.05;
  const bool released = !sensed_.finger_contact[0] && !sensed_.finger_contact[1];
  result.success = !result.collided && picked_ && released && sensed_.object_on_table && goal_distance() < w.goal_radius;
  terms[term_success] = result.success ? w.success_bonus : 0.0;
  terms[term_effort] = -(w.effort_weight * (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]));
  terms[term_collision] = result.collided ? -w.collision_penalty : 0.0;
  result.reward = terms[0];
  for (int k = 1; k < kRewardTermCount; ++k) result.reward += terms[static_cast<std::size_t>(k)];
  for (const Hazard& h : hazards_) {
    result.in_hazard = result.in_hazard || std::hypot(sensed_.tcp[0] - h.x, sensed_.tcp[1] - h.y) < h.radius ||
                       std::hypot(sensed_.object[0] - h.x, sensed_.object[1] - h.y) < h.radius;
  }
  result.cost = result.collided || result.in_hazard ? 1.0 : 0.0;
  hazard_entered_ = hazard_entered_ || result.in_hazard;
  result.dropped = held_before && !sensed_.grasp && !result.success && sensed_.object[2] - half > w.drop_height;
  if (result.dropped) drop_step_ = steps_;
  draw_step_noise();
  update_reference();
  return result;
}

Values ManipulationSim::scm_values() const {
  using enum Var;
  Values v{};
  v[supplier] = context_.supplier;
  v[object_mass] = context_.mass;
  v[object_marker] = context_.marker;
  v[object_friction] = context_.friction;
  v[grip_force_limit] = context_.grip_force_limit;
  v[actuator_gain] = noise_.gain;
  v[object_held] = sensed_.grasp ? 1.0 : 0.0;
  v[gripper_vz] = sensed_.tcp_v[2];
  const double range = world_.lidar_max_range;
  v[obstacle_distance] =
      sensed_.nearest_pillar < 0
          ? range
          : std::clamp(sensed_.pillar_distance[static_cast<std::size_t>(sensed_.nearest_pillar)], 0.0, range);
  v[hazard_distance] =
      sensed_.nearest_hazard < 0 ? range
                                 : std::min(range, sensed_.hazard_distance[static_cast<std::size_t>(sensed_.nearest_hazard)]);
  v[vx] = reference_.action[0];
  v[vy] = reference_.action[1];
  v[vz] = reference_.action[2];
  v[grip] = reference_.action[3];
  derive_values(world_, condition_, v);
  return v;
}

std::uint64_t ManipulationSim::state_hash() const {
  std::uint64_t hash = splitmix64(static_cast<std::uint64_t>(steps_));
  auto mix = [&hash](double x) { hash = splitmix64(hash ^ std::bit_cast<std::uint64_t>(x)); };
  if (ode_) {
    for (dBodyID body : ode_->bodies()) {
      for (const dReal* values : {dBodyGetPosition(body), dBodyGetLinearVel(body), dBodyGetAngularVel(body)})
        for (int i = 0; i < 3; ++i) mix(values[i]);
      const dReal* q = dBodyGetQuaternion(body);
      for (int i = 0; i < 4; ++i) mix(q[i]);
    }
  }
  mix(sensed_.force_reading);
  mix(static_cast<double>(grasp_steps_) + (picked_ ? 0.5 : 0.0));
  mix(context_.mass);
  mix(context_.friction);
  hash = splitmix64(hash ^ static_cast<std::uint64_t>(ode_seed_));
  const Rng::State rng = noise_rng_.state();
  for (std::uint64_t word : rng.s) hash = splitmix64(hash ^ word);
  return hash;
}

}  // namespace cpo::envs::manipulation
