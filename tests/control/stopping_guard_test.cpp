// The stopping guard against the worst cases of the map's discretisation and of the vehicle's
// dynamics: the map is a real OccupancyGrid + DistanceMap built by marking the voxels the true
// geometry touches, the vehicle a double integrator at its acceleration limit with the
// setpoint latency of the simulator, and the pass/fail quantity is the *true* clearance.
#include "cinepilot/control/stopping_guard.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "cinepilot/control/trajectory_follower.hpp"
#include "cinepilot/core/primitive_field.hpp"
#include "cinepilot/mapping/distance_map.hpp"
#include "cinepilot/mapping/occupancy_grid.hpp"

namespace cinepilot::control {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kRadius = 0.35;  // drone radius [m], as in config/cinepilot.yaml

// ---- geometry and map helpers -------------------------------------------------------------

PrimitiveField truthOf(const std::vector<Primitive>& shapes) {
  PrimitiveField::Config c;
  c.ground_z.reset();  // the grid's own boundary is far; no ground in these scenes
  PrimitiveField f(c);
  for (const auto& s : shapes) f.add(s);
  f.finalize();
  return f;
}

double boxPointDistance(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                        const Eigen::Vector3d& p) {
  return (p - p.cwiseMax(lo).cwiseMin(hi)).norm();
}

// Exact "does the voxel [lo, hi] touch the shape" for the shapes used here (capsules must be
// axis-aligned, which the scenes are).
bool touches(const Primitive& shape, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  if (const auto* c = std::get_if<Cylinder>(&shape)) {
    if (hi.z() < c->z_min || lo.z() > c->z_max) return false;
    const Eigen::Vector2d q = c->center.cwiseMax(lo.head<2>()).cwiseMin(hi.head<2>());
    return (q - c->center).norm() <= c->radius_m;
  }
  if (const auto* s = std::get_if<Sphere>(&shape)) {
    return boxPointDistance(lo, hi, s->center) <= s->radius_m;
  }
  if (const auto* b = std::get_if<Box>(&shape)) {
    return (b->min.array() <= hi.array()).all() && (b->max.array() >= lo.array()).all();
  }
  const auto& k = std::get<Capsule>(shape);
  // Axis-aligned segment: the distance splits into the gap along the axis and the distance of
  // the (constant) cross-section point to the box's cross-section.
  int axis = 0;
  (k.to - k.from).cwiseAbs().maxCoeff(&axis);
  const double a0 = std::min(k.from[axis], k.to[axis]), a1 = std::max(k.from[axis], k.to[axis]);
  double sq = 0;
  for (int i = 0; i < 3; ++i) {
    double gap = 0;
    if (i == axis) {
      gap = std::max({0.0, lo[i] - a1, a0 - hi[i]});
    } else {
      gap = std::max({0.0, lo[i] - k.from[i], k.from[i] - hi[i]});
    }
    sq += gap * gap;
  }
  return std::sqrt(sq) <= k.radius_m;
}

// An occupancy grid + distance map that learns the true geometry by marking voxels: a voxel
// becomes Occupied if any shape touches it, Free otherwise, when it is "sensed".
struct MarkedMap {
  mapping::GridSpec spec;
  mapping::OccupancyGrid grid;
  mapping::DistanceMap map;
  std::vector<Primitive> shapes;
  std::vector<std::uint8_t> known;

  MarkedMap(const mapping::GridSpec& s, std::vector<Primitive> sh)
      : spec(s), grid(s), map(s, 5.0), shapes(std::move(sh)), known(s.numVoxels(), 0) {}

  std::uint8_t truthValue(const Eigen::Vector3i& v) const {
    const Eigen::Vector3d lo = spec.origin + v.cast<double>() * spec.resolution;
    const Eigen::Vector3d hi = lo + Eigen::Vector3d::Constant(spec.resolution);
    for (const auto& s : shapes) {
      if (touches(s, lo, hi)) return 255;
    }
    return 0;
  }
  // Senses every voxel whose centre satisfies `pred`; updates the distance map incrementally.
  template <class Pred>
  void sense(const Eigen::Vector3i& from, const Eigen::Vector3i& to, Pred pred) {
    mapping::VoxelChanges changes;
    for (int k = std::max(0, from.z()); k < std::min(spec.size.z(), to.z()); ++k) {
      for (int j = std::max(0, from.y()); j < std::min(spec.size.y(), to.y()); ++j) {
        for (int i = std::max(0, from.x()); i < std::min(spec.size.x(), to.x()); ++i) {
          const Eigen::Vector3i v(i, j, k);
          const std::size_t idx = spec.indexUnchecked(v);
          if (known[idx] || !pred(spec.centre(v))) continue;
          known[idx] = 1;
          grid.setValue(v, truthValue(v), changes);
        }
      }
    }
    map.update(grid, changes);
  }
  void senseAll() {
    sense(Eigen::Vector3i::Zero(), spec.size, [](const Eigen::Vector3d&) { return true; });
  }
  // An ideal LiDAR of range `range_m` without occlusion: everything within range is known.
  void senseSphere(const Eigen::Vector3d& c, double range_m) {
    const Eigen::Vector3i lo = spec.voxelAtUnchecked(c - Eigen::Vector3d::Constant(range_m));
    const Eigen::Vector3i hi =
        spec.voxelAtUnchecked(c + Eigen::Vector3d::Constant(range_m)) + Eigen::Vector3i::Ones();
    sense(lo, hi, [&](const Eigen::Vector3d& p) { return (p - c).norm() <= range_m; });
  }
};

mapping::GridSpec gridSpec(double res, const Eigen::Vector3d& origin, const Eigen::Vector3d& extent) {
  mapping::GridSpec s;
  s.origin = origin;
  s.resolution = res;
  s.size = (extent / res).array().ceil().cast<int>();
  return s;
}

// ---- the vehicle: a double integrator at its acceleration limit ---------------------------
// The position loop of the simulator's vehicle (sim/sim_vehicle.hpp), re-implemented here so
// that the control tests do not depend on the simulator: v_des = v_sp + kp e (the kp part
// capped at the braking speed sqrt(2 * 0.7 * a_max |e|)), a = (v_des - v) / tau saturated at
// a_max. A hold latches the current position. Setpoints act `latency_s` after they are sent.
struct Vehicle {
  double a_max = 6.0, v_max = 15.0, kp = 1.2, tau = 0.25, brake_fraction = 0.7;
  Eigen::Vector3d p = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
  Setpoint sp;

  void apply(const Setpoint& s) {
    sp = s;
    if (s.hold) {
      sp.position_W = p;
      sp.velocity_W.setZero();
    }
  }
  void step(double dt) {
    const Eigen::Vector3d e = sp.position_W - p;
    Eigen::Vector3d p_term = kp * e;
    const double cap = std::sqrt(2 * brake_fraction * a_max * e.norm());
    if (p_term.norm() > cap) p_term *= cap / p_term.norm();
    Eigen::Vector3d v_des = sp.velocity_W + p_term;
    if (v_des.norm() > v_max) v_des *= v_max / v_des.norm();
    Eigen::Vector3d a = (v_des - v) / std::max(tau, dt);
    if (a.norm() > a_max) a *= a_max / a.norm();
    if ((a * dt).norm() > (v_des - v).norm()) a = (v_des - v) / dt;
    v += a * dt;
    p += v * dt;
  }
};

// A "planner" that ignores the obstacle: a straight constant-velocity line, re-planned every
// 0.2 s from the line itself (so it keeps going through or past the obstacle).
Trajectory plannedLine(const Eigen::Vector3d& start, const Eigen::Vector3d& vel, double t0,
                       Eigen::Vector3d* q0) {
  Trajectory t;
  t.t0 = t0;
  t.dt = 0.1;
  t.waypoints.resize(30, 3);
  for (int i = 1; i <= 30; ++i) t.waypoints.row(i - 1) = (start + vel * (t0 + i * t.dt)).transpose();
  t.yaw.assign(30, std::atan2(vel.y(), vel.x()));
  *q0 = start + vel * t0;
  return t;
}

struct Scenario {
  std::string name;
  std::vector<Primitive> shapes;
  Eigen::Vector3d start, velocity;  // initial state and the planned line's velocity
  double duration_s = 6.0;
  double lidar_range_m = 0;     // 0: the whole map is known from the start
  double known_up_to_x = kInf;  // with a LiDAR: space with x below this is known at the start
};

struct LoopResult {
  double min_true_clearance_m = kInf;
  FollowStats stats;
  double final_speed_mps = 0;
  double max_x = -kInf;
};

enum class Gates { kGuardOnly, kFlightDefaults };

TrajectoryFollower::Config followerConfig(double res, Gates gates, bool guard_on) {
  TrajectoryFollower::Config c;
  c.rate_hz = 20.0;
  c.guard.enabled = guard_on;
  c.guard.map_resolution_m = res;
  c.guard.drone_radius_m = kRadius;
  c.guard.decel_mps2 = 4.0;
  c.guard.max_accel_mps2 = 6.0;
  c.guard.latency_s = 1.0 / c.rate_hz + 0.01;  // one control period + one simulator step
  if (gates == Gates::kGuardOnly) {
    c.safety_margin_m = 0.01;  // the older gates practically off: the guard alone must do it
    c.braking_decel_mps2 = 0.0;
  } else {
    c.safety_margin_m = 1.0;  // runtime::flightControlDefaults
    c.braking_decel_mps2 = 4.0;
  }
  return c;
}

LoopResult closedLoop(const Scenario& sc, double res, const TrajectoryFollower::Config& config) {
  const mapping::GridSpec spec =
      gridSpec(res, Eigen::Vector3d(-10, -12, -4), Eigen::Vector3d(80, 24, 18));
  MarkedMap m(spec, sc.shapes);
  if (sc.lidar_range_m > 0) {
    const double x_known = sc.known_up_to_x;
    m.sense(Eigen::Vector3i::Zero(), spec.size,
            [&](const Eigen::Vector3d& p) { return p.x() < x_known; });
  } else {
    m.senseAll();
  }
  const PrimitiveField truth = truthOf(sc.shapes);
  TrajectoryFollower follower(config);
  Vehicle veh;
  veh.p = sc.start;
  veh.v = sc.velocity;
  veh.sp.position_W = sc.start;
  veh.sp.velocity_W = sc.velocity;

  const double sim_dt = 0.005, period = config.period_s(), latency = config.guard.latency_s;
  std::deque<std::pair<double, Setpoint>> in_flight;  // (time it acts, setpoint)
  double next_control = 0, next_plan = 0, next_scan = 0;
  Trajectory traj;
  Eigen::Vector3d q0;
  LoopResult out;
  const int steps = static_cast<int>(std::round(sc.duration_s / sim_dt));
  for (int n = 0; n <= steps; ++n) {
    const double t = n * sim_dt;
    if (sc.lidar_range_m > 0 && t + 1e-9 >= next_scan) {
      next_scan += 0.1;  // 10 Hz LiDAR
      m.senseSphere(veh.p, sc.lidar_range_m);
    }
    if (t + 1e-9 >= next_plan) {
      next_plan += 0.2;  // 5 Hz planner
      traj = plannedLine(sc.start, sc.velocity, t, &q0);
    }
    if (t + 1e-9 >= next_control) {
      next_control += period;
      VehicleState s;
      s.timestamp = t;
      s.position_W = veh.p;
      s.velocity_W = veh.v;
      s.yaw_rad = 0;
      const auto r = follower.update(t, s, &traj, &m.map, &q0);
      in_flight.emplace_back(t + latency, r.setpoint);
    }
    while (!in_flight.empty() && in_flight.front().first <= t + 1e-9) {
      veh.apply(in_flight.front().second);
      in_flight.pop_front();
    }
    out.min_true_clearance_m = std::min(out.min_true_clearance_m, truth.distance(veh.p));
    out.max_x = std::max(out.max_x, veh.p.x());
    veh.step(sim_dt);
  }
  out.stats = follower.stats();
  out.final_speed_mps = veh.v.norm();
  return out;
}

// The worst cases of the brief. Flight height 5 m; the vehicle starts 40 m before the obstacle
// at 12 m/s on a line that goes straight into (or grazes) it.
std::vector<Scenario> worstCases(double res) {
  std::vector<Scenario> out;
  const double corner_x = 40.0;  // a voxel corner at both resolutions (origin -10)
  {
    Scenario s;
    s.name = "trunk_at_voxel_corner_head_on";
    s.shapes = {Cylinder{Eigen::Vector2d(corner_x, 0.0), 0.15, -4, 14}};
    s.start = Eigen::Vector3d(0, 0, 5);
    s.velocity = Eigen::Vector3d(12, 0, 0);
    out.push_back(s);
  }
  {
    // Inside one voxel column, next to a corner: the map's worst over-statement.
    Scenario s;
    s.name = "trunk_inside_voxel_head_on";
    const double off = 0.16;  // radius 0.15: touches only the voxel column it is in
    s.shapes = {Cylinder{Eigen::Vector2d(corner_x + off, off), 0.15, -4, 14}};
    s.start = Eigen::Vector3d(0, off, 5);
    s.velocity = Eigen::Vector3d(12, 0, 0);
    out.push_back(s);
  }
  {
    // Glancing: 10 deg off the line to the trunk, the planned line passes 0.2 m from its
    // surface (inside the drone radius).
    Scenario s;
    s.name = "trunk_at_voxel_corner_glancing";
    s.shapes = {Cylinder{Eigen::Vector2d(corner_x, 0.0), 0.15, -4, 14}};
    const double ang = 10.0 * M_PI / 180.0;
    const Eigen::Vector3d dir(std::cos(ang), std::sin(ang), 0);
    const Eigen::Vector3d normal(-std::sin(ang), std::cos(ang), 0);
    const Eigen::Vector3d closest = Eigen::Vector3d(corner_x, 0, 5) - normal * (0.15 + 0.2);
    s.start = closest - dir * 40.0;
    s.velocity = 12.0 * dir;
    out.push_back(s);
  }
  {
    // A thin horizontal wire across the line, at the flight height, along y.
    Scenario s;
    s.name = "horizontal_wire";
    s.shapes = {Capsule{Eigen::Vector3d(corner_x + 0.3, -12, 5.02),
                        Eigen::Vector3d(corner_x + 0.3, 12, 5.02), 0.02}};
    s.start = Eigen::Vector3d(0, 0.3, 5);
    s.velocity = Eigen::Vector3d(12, 0, 0);
    out.push_back(s);
  }
  {
    // A wall across the line that the LiDAR (8 m range) sees only once it is 8 m away; what
    // lies beyond x = 25 is unknown at the start.
    Scenario s;
    s.name = "wall_at_lidar_range_edge";
    s.shapes = {Box{Eigen::Vector3d(corner_x, -12, -4), Eigen::Vector3d(corner_x + 0.4, 12, 14)}};
    s.start = Eigen::Vector3d(0, 0, 5);
    s.velocity = Eigen::Vector3d(12, 0, 0);
    s.lidar_range_m = 8.0;
    s.known_up_to_x = 25.0;
    out.push_back(s);
  }
  (void)res;
  return out;
}

class WorstCases : public ::testing::TestWithParam<std::tuple<double, Gates>> {};

TEST_P(WorstCases, TrueClearanceStaysAboveTheDroneRadius) {
  const double res = std::get<0>(GetParam());
  const Gates gates = std::get<1>(GetParam());
  for (const Scenario& sc : worstCases(res)) {
    const LoopResult r = closedLoop(sc, res, followerConfig(res, gates, true));
    std::printf("[guard] res %.2f m %-16s %-32s min true clearance %.3f m, guard brakes %llu, "
                "no safe stop %llu, holds %llu, guard min map clearance %.3f m, got to x = %.1f\n",
                res, gates == Gates::kGuardOnly ? "guard-only" : "flight-defaults",
                sc.name.c_str(), r.min_true_clearance_m,
                static_cast<unsigned long long>(r.stats.guard_interventions),
                static_cast<unsigned long long>(r.stats.guard_no_safe_stop),
                static_cast<unsigned long long>(r.stats.holds()), r.stats.guard_min_map_clearance_m,
                r.max_x);
    EXPECT_GE(r.min_true_clearance_m, kRadius) << sc.name << " at " << res << " m";
    EXPECT_EQ(r.stats.guard_no_safe_stop, 0u) << sc.name;
    EXPECT_EQ(r.stats.guard_interventions, r.stats.count(FollowStatus::kGuardBrake) +
                                               r.stats.count(FollowStatus::kGuardSlide));
    // The guard acted (the planned line is a collision course in every case).
    EXPECT_GT(r.stats.guard_interventions, 0u) << sc.name;
  }
}

INSTANTIATE_TEST_SUITE_P(Resolutions, WorstCases,
                         ::testing::Combine(::testing::Values(1.0, 0.5),
                                            ::testing::Values(Gates::kGuardOnly,
                                                              Gates::kFlightDefaults)));

// The same closed loop without the guard collides: the scenes are real worst cases, and the
// assertion above can fail.
TEST(WorstCasesWithoutGuard, HeadOnTrunkAndWireCollide) {
  for (const double res : {1.0, 0.5}) {
    for (const Scenario& sc : worstCases(res)) {
      if (sc.name != "trunk_inside_voxel_head_on" && sc.name != "horizontal_wire") continue;
      const LoopResult r = closedLoop(sc, res, followerConfig(res, Gates::kGuardOnly, false));
      std::printf("[no guard] res %.2f m %-32s min true clearance %.3f m\n", res, sc.name.c_str(),
                  r.min_true_clearance_m);
      EXPECT_LT(r.min_true_clearance_m, kRadius) << sc.name;
      EXPECT_EQ(r.stats.guard_interventions, 0u);
    }
  }
}

// A guard brake must slow the vehicle down. Here no stop is ever provable (the map is known
// only 8 m ahead and a 3 m sensor reveals little more), so the guard brakes on every tick with
// the better of its two unprovable stops. Before the rest point was latched over consecutive
// brakes it was recomputed from every new state, v delay + v^2 / (2 decel) ahead again, and
// this vehicle's position loop (the simulator's) then kept its 12 m/s: it flew on into the
// unknown, faster than it came (x = 52.9 m and 14.7 m/s after 4 s). Latched, the vehicle
// decelerates onto one point (x = 18.9 m, at rest).
TEST(StoppingGuardLoop, BrakesThatCannotBeProvenStillStopTheVehicle) {
  Scenario sc;
  sc.name = "unknown_ahead";
  sc.start = Eigen::Vector3d(0, 0, 5);
  sc.velocity = Eigen::Vector3d(12, 0, 0);
  sc.duration_s = 4.0;
  sc.shapes = {Sphere{Eigen::Vector3d(-8, 10, 12), 0.1}};  // something, far away
  sc.lidar_range_m = 3.0;
  sc.known_up_to_x = 8.0;
  const TrajectoryFollower::Config config = followerConfig(1.0, Gates::kGuardOnly, true);
  const LoopResult r = closedLoop(sc, 1.0, config);
  std::printf(
      "[guard] unknown ahead: got to x = %.2f m, final speed %.2f m/s, brakes %llu, "
      "no safe stop %llu\n",
      r.max_x, r.final_speed_mps,
      static_cast<unsigned long long>(r.stats.count(FollowStatus::kGuardBrake)),
      static_cast<unsigned long long>(r.stats.guard_no_safe_stop));
  EXPECT_GT(r.stats.guard_no_safe_stop, 0u);  // the case this test is about
  // The first brake's rest point: 12 m/s coasting over the latency, then 4 m/s^2.
  const double rest_x = 12.0 * config.guard.latency_s + 12.0 * 12.0 / (2 * config.guard.decel_mps2);
  EXPECT_LT(r.max_x, rest_x + 0.5);
  EXPECT_LT(r.final_speed_mps, 0.3);
}

// In open space the guard never brakes: the vehicle keeps its 12 m/s.
TEST(StoppingGuardLoop, OpenSpaceIsNotSlowed) {
  Scenario sc;
  sc.name = "open";
  sc.start = Eigen::Vector3d(0, 0, 5);
  sc.velocity = Eigen::Vector3d(12, 0, 0);
  sc.duration_s = 3.0;
  sc.shapes = {Sphere{Eigen::Vector3d(-8, 10, 12), 0.1}};  // something, far away
  const LoopResult r = closedLoop(sc, 0.5, followerConfig(0.5, Gates::kFlightDefaults, true));
  EXPECT_EQ(r.stats.guard_interventions, 0u);
  EXPECT_NEAR(r.final_speed_mps, 12.0, 0.1);
}

// ---- the map error bound, measured ----------------------------------------------------------

// Half a voxel diagonal alone is not enough between voxel centres: this measured 0.900 m at
// 1 m resolution (h = 0.866 m), hence the interpolation term in mapErrorBound().
TEST(MapErrorBound, FieldOverstatesTrueClearanceByAtMostTheBound) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (const double res : {1.0, 0.5}) {
    StoppingGuardConfig c;
    c.map_resolution_m = res;
    const StoppingGuard guard(c);
    double worst = -kInf;
    for (int trial = 0; trial < 24; ++trial) {
      // Obstacles at random sub-voxel offsets: trunks, wires along x, tiny spheres.
      const Eigen::Vector3d off(u01(rng) * res, u01(rng) * res, u01(rng) * res);
      // Built in one expression: a default-constructed variant assigned in a switch made
      // GCC 12 warn -Wmaybe-uninitialized (a false positive) on every build.
      const Primitive shape = [&]() -> Primitive {
        switch (trial % 3) {
          case 0: return Cylinder{Eigen::Vector2d(off.x(), off.y()), 0.15, -6, 6};
          case 1: return Capsule{Eigen::Vector3d(-6, off.y(), off.z()),
                                 Eigen::Vector3d(6, off.y(), off.z()), 0.02};
          default: return Sphere{off, 0.01};
        }
      }();
      const mapping::GridSpec spec =
          gridSpec(res, Eigen::Vector3d(-6, -6, -6), Eigen::Vector3d(12, 12, 12));
      MarkedMap m(spec, {shape});
      m.senseAll();
      const PrimitiveField truth = truthOf({shape});
      for (int q = 0; q < 4000; ++q) {
        const Eigen::Vector3d p(-3 + 6 * u01(rng), -3 + 6 * u01(rng), -3 + 6 * u01(rng));
        const double c_true = truth.distance(p);
        if (c_true < 0.02 || c_true > 3.0) continue;
        worst = std::max(worst, m.map.distance(p) - c_true);
      }
    }
    std::printf("[map error] res %.2f m: largest over-statement %.3f m, half diagonal %.3f m, "
                "bound %.3f m\n",
                res, worst, 0.5 * std::sqrt(3.0) * res, guard.mapErrorBound());
    EXPECT_LE(worst, guard.mapErrorBound()) << res;
    EXPECT_GT(worst, 0.5 * guard.mapErrorBound()) << "the scenes should come near the bound";
  }
}

// ---- unit behaviour -----------------------------------------------------------------------

PrimitiveField wallAtX(double x) {
  return truthOf({Box{Eigen::Vector3d(x, -50, -50), Eigen::Vector3d(x + 1, 50, 50)}});
}

TEST(StoppingGuard, ConfigValidatesEveryFieldByName) {
  const StoppingGuardConfig ok;
  EXPECT_FALSE(ok.validate().has_value());
  const auto bad = [](auto mutate, const char* name) {
    StoppingGuardConfig c;
    mutate(c);
    ASSERT_TRUE(c.validate().has_value()) << name;
    EXPECT_NE(c.validate()->find(std::string("control.guard.") + name), std::string::npos)
        << *c.validate();
    EXPECT_THROW(StoppingGuard{c}, std::invalid_argument);
  };
  bad([](auto& c) { c.map_resolution_m = -0.1; }, "map_resolution_m");
  bad([](auto& c) { c.map_resolution_m = std::nan(""); }, "map_resolution_m");
  bad([](auto& c) { c.drone_radius_m = 6; }, "drone_radius_m");
  bad([](auto& c) { c.decel_mps2 = 0; }, "decel_mps2");
  bad([](auto& c) { c.decel_mps2 = 7; }, "decel_mps2");  // above max_accel_mps2 = 6
  bad([](auto& c) { c.max_accel_mps2 = 0; }, "max_accel_mps2");
  bad([](auto& c) { c.latency_s = -0.01; }, "latency_s");
  bad([](auto& c) { c.latency_s = 2; }, "latency_s");
  bad([](auto& c) { c.max_samples = 3; }, "max_samples");
  const std::string s = ok.toString();
  for (const char* f : {"guard.enabled=", "guard.map_resolution_m=", "guard.drone_radius_m=",
                        "guard.decel_mps2=", "guard.max_accel_mps2=", "guard.latency_s=",
                        "guard.max_samples="}) {
    EXPECT_NE(s.find(f), std::string::npos) << f << " in " << s;
  }
  // The follower's config carries and validates it, and prints every field.
  TrajectoryFollower::Config fc;
  fc.guard.latency_s = -1;
  ASSERT_TRUE(fc.validate().has_value());
  EXPECT_NE(fc.validate()->find("control.guard.latency_s"), std::string::npos);
  const std::string fs = TrajectoryFollower::Config{}.toString();
  for (const char* f : {"rate_hz=", "safety_margin_m=", "stale_timeout_s=", "interpolation=",
                        "require_map=", "segment_samples=", "max_feedforward_speed_mps=",
                        "braking_decel_mps2=", "braking_step_m=", "guard.latency_s="}) {
    EXPECT_NE(fs.find(f), std::string::npos) << f << " in " << fs;
  }
}

TEST(StoppingGuard, ErrorBoundIsHalfTheVoxelDiagonalPlusTheInterpolationExcess) {
  StoppingGuardConfig c;
  c.map_resolution_m = 0.5;
  c.drone_radius_m = 0.35;
  const StoppingGuard g(c);
  const double h = std::sqrt(3.0) / 4.0;
  EXPECT_NEAR(g.mapErrorBound(), h + 3 * 0.25 / (8 * (0.35 + h)), 1e-12);
  EXPECT_NEAR(g.requiredClearance(), 0.35 + g.mapErrorBound(), 1e-12);
  c.map_resolution_m = 1.0;
  EXPECT_NEAR(StoppingGuard(c).mapErrorBound(), 1.174, 5e-4);
  c.map_resolution_m = 0;  // exact field
  EXPECT_EQ(StoppingGuard(c).mapErrorBound(), 0.0);
}

TEST(StoppingGuard, StopLengthAndTheWallItNeeds) {
  StoppingGuardConfig c;  // res 1, radius 0.35, decel 4, a_max 6
  const StoppingGuard g(c);
  const Eigen::Vector3d p(0, 0, 0), v(10, 0, 0);
  const double delay = 0.1;
  const double coast = 10 * delay, onset = 10 + 6 * delay;
  const double length = coast + onset * onset / 8.0;
  // Far wall: safe, and the check reports the nominal stop.
  StopCheck far = g.check(p, v, delay, wallAtX(length + g.requiredClearance() + 2.0));
  EXPECT_TRUE(far.safe);
  EXPECT_FALSE(far.recovery);
  EXPECT_NEAR(far.length_m, length, 1e-9);
  EXPECT_NEAR(far.stop_point_W.x(), coast + 100.0 / 8.0, 1e-9);
  EXPECT_GT(far.samples, 1);
  EXPECT_NEAR(far.min_map_clearance_m, length + g.requiredClearance() + 2.0 - length, 1e-6);
  // A wall the stop would reach within the required clearance: unsafe, at the far end.
  StopCheck near = g.check(p, v, delay, wallAtX(length + g.requiredClearance() - 0.05));
  EXPECT_FALSE(near.safe);
  EXPECT_GT(near.violation_at_m, 0.5 * length);
  EXPECT_LT(near.worst_margin_m, 0.05);  // the proof ran out of room (steps shrink to 0)
  // Harder braking is shorter.
  StopCheck hard = g.check(p, v, delay, wallAtX(100), 6.0);
  EXPECT_LT(hard.length_m, far.length_m);
}

TEST(StoppingGuard, TubeWidensWithTheDirectionTheVehicleCouldTake) {
  // A thin post just beside the nominal line near the end of the stop: inside the tube the
  // vehicle could sweep when it may still accelerate sideways for the delay, outside it when
  // the delay is zero.
  StoppingGuardConfig c;
  c.map_resolution_m = 0;  // exact field: only the tube matters
  c.drone_radius_m = 0.3;
  const StoppingGuard g(c);
  const Eigen::Vector3d p(0, 0, 5), v(12, 0, 0);
  const double length0 = 144.0 / 8.0;
  const PrimitiveField post = truthOf({Cylinder{Eigen::Vector2d(length0 - 1.0, 0.9), 0.1, 0, 10}});
  EXPECT_TRUE(g.check(p, v, 0.0, post).safe);
  EXPECT_FALSE(g.check(p, v, 0.11, post).safe);
}

TEST(StoppingGuard, UnknownSpaceIsAnObstacle) {
  // A field whose distance says free everywhere but that knows nothing beyond x = 5.
  struct HalfKnown final : SignedDistanceField {
    double distance(const Eigen::Vector3d&, Eigen::Vector3d* g) const override {
      if (g) g->setZero();
      return 50.0;
    }
    bool isKnownFree(const Eigen::Vector3d& p) const override { return p.x() < 5.0; }
  } field;
  const StoppingGuard g;
  EXPECT_TRUE(g.check(Eigen::Vector3d::Zero(), Eigen::Vector3d(2, 0, 0), 0.05, field).safe);
  EXPECT_FALSE(g.check(Eigen::Vector3d::Zero(), Eigen::Vector3d(8, 0, 0), 0.05, field).safe);
  // The default isKnownFree is distance > 0.
  const PrimitiveField wall = wallAtX(3);
  EXPECT_TRUE(wall.isKnownFree(Eigen::Vector3d(2.9, 0, 0)));
  EXPECT_FALSE(wall.isKnownFree(Eigen::Vector3d(3.1, 0, 0)));
}

TEST(StoppingGuard, RecoveryLetsTheVehicleLeaveButNotGoDeeper) {
  const StoppingGuard g;  // required ~1.22 m
  const PrimitiveField wall = wallAtX(1.0);
  const Eigen::Vector3d p(0.3, 0, 0);  // 0.7 m from the wall: inside the requirement
  const StopCheck away = g.check(p, Eigen::Vector3d(-2, 0, 0), 0.05, wall);
  EXPECT_TRUE(away.recovery);
  EXPECT_TRUE(away.safe);
  EXPECT_FALSE(g.check(p, Eigen::Vector3d(1, 0, 0), 0.05, wall).safe);
  // Hovering: the direction to the setpoint decides.
  const Eigen::Vector3d back(-1, 0, 0), forward(1, 0, 0);
  EXPECT_TRUE(g.check(p, Eigen::Vector3d::Zero(), 0.1, wall, std::nullopt, &back).safe);
  EXPECT_FALSE(g.check(p, Eigen::Vector3d::Zero(), 0.1, wall, std::nullopt, &forward).safe);
}

TEST(StoppingGuard, AtRestJustOutsideTheRequirementTheRecoveryRuleApplies) {
  // The band where a stop from rest cannot be proven (its tube widens at 2 per metre), just
  // outside the requirement: moving along the wall or away is allowed, towards it is not.
  const StoppingGuard g;
  const double delay = 0.05;
  const double rho = 0.5 * g.config().max_accel_mps2 * delay * delay;
  const double gap = g.requiredClearance() + rho + 0.07;  // floor 0.06 < 0.07 < floor + band
  const PrimitiveField wall = wallAtX(gap);
  const Eigen::Vector3d p = Eigen::Vector3d::Zero();
  const Eigen::Vector3d along(0, 1, 0), away(-1, 0, 0), toward(1, 0, 0);
  const StopCheck parallel = g.check(p, Eigen::Vector3d::Zero(), delay, wall, std::nullopt, &along);
  EXPECT_TRUE(parallel.safe);
  EXPECT_TRUE(parallel.recovery);
  EXPECT_TRUE(g.check(p, Eigen::Vector3d::Zero(), delay, wall, std::nullopt, &away).safe);
  EXPECT_FALSE(g.check(p, Eigen::Vector3d::Zero(), delay, wall, std::nullopt, &toward).safe);
  // Further out the proof itself passes, and it is the proof's answer.
  const PrimitiveField far = wallAtX(gap + 0.5);
  const StopCheck proven = g.check(p, Eigen::Vector3d::Zero(), delay, far, std::nullopt, &toward);
  EXPECT_TRUE(proven.safe);
  EXPECT_FALSE(proven.recovery);
}

TEST(StoppingGuard, NonFiniteInputIsUnsafe) {
  const StoppingGuard g;
  const PrimitiveField wall = wallAtX(100);
  const double nan = std::nan("");
  EXPECT_FALSE(g.check(Eigen::Vector3d(nan, 0, 0), Eigen::Vector3d::Zero(), 0.1, wall).safe);
  EXPECT_FALSE(g.check(Eigen::Vector3d::Zero(), Eigen::Vector3d(nan, 0, 0), 0.1, wall).safe);
  EXPECT_FALSE(g.check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), nan, wall).safe);
  EXPECT_FALSE(g.check(Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero(), -1, wall).safe);
}

TEST(StoppingGuard, FollowerBrakesWithItsOwnStatusAndCounts) {
  // 10 m/s toward a wall 10 m ahead: the stop needs more than that at 4 m/s^2.
  const PrimitiveField wall = wallAtX(20);
  Trajectory traj;
  traj.t0 = 0;
  traj.dt = 0.1;
  traj.waypoints.resize(5, 3);
  for (int i = 0; i < 5; ++i) traj.waypoints.row(i) << 10 + 1.0 * (i + 1), 0, 5;
  VehicleState s;
  s.position_W = Eigen::Vector3d(10, 0, 5);
  s.velocity_W = Eigen::Vector3d(10, 0, 0);
  TrajectoryFollower follower;  // guard on by default
  const Eigen::Vector3d q0(10, 0, 5);
  auto r = follower.update(0.0, s, &traj, &wall, &q0);
  EXPECT_EQ(r.status, FollowStatus::kGuardBrake) << toString(r.status);
  EXPECT_FALSE(isHold(r.status));
  EXPECT_FALSE(r.setpoint.hold);
  EXPECT_EQ(r.setpoint.velocity_W, Eigen::Vector3d::Zero());
  EXPECT_GT(r.setpoint.position_W.x(), 10.0);  // the rest point lies ahead, on the line
  EXPECT_NEAR(r.setpoint.position_W.y(), 0.0, 1e-12);
  EXPECT_EQ(follower.stats().guard_interventions, 1u);
  EXPECT_EQ(follower.stats().count(FollowStatus::kGuardBrake), 1u);
  EXPECT_TRUE(std::isfinite(follower.stats().guard_min_map_clearance_m));
  EXPECT_TRUE(std::isfinite(r.guard_map_clearance_m));
  // Not moving: the guard lets it track.
  s.velocity_W.setZero();
  s.position_W = Eigen::Vector3d(10.5, 0, 5);
  r = follower.update(0.05, s, &traj, &wall, &q0);
  EXPECT_EQ(r.status, FollowStatus::kTracking) << toString(r.status);
  // Guard on needs the velocity: NaN holds.
  s.velocity_W.x() = std::nan("");
  r = follower.update(0.1, s, &traj, &wall, &q0);
  EXPECT_EQ(r.status, FollowStatus::kHoldInvalidInput);
  EXPECT_STREQ(std::string(toString(FollowStatus::kGuardBrake)).c_str(), "guard_brake");
  EXPECT_EQ(kFollowStatusCount, static_cast<std::size_t>(FollowStatus::kGuardSlide) + 1);
}

}  // namespace
}  // namespace cinepilot::control

namespace cinepilot::control {
namespace {

// Replans every 0.2 s from where the vehicle is: a straight line towards a goal behind a trunk
// (a planner that keeps pointing past the obstacle, as near trunks in forest_biker.yaml).
Trajectory lineTowards(const Eigen::Vector3d& from, const Eigen::Vector3d& goal, double speed,
                       double t0) {
  Trajectory t;
  t.t0 = t0;
  t.dt = 0.1;
  t.waypoints.resize(30, 3);
  const Eigen::Vector3d dir = (goal - from).normalized();
  for (int i = 1; i <= 30; ++i) t.waypoints.row(i - 1) = (from + dir * speed * i * t.dt).transpose();
  return t;
}

struct SlideRun {
  double travelled_m = 0;         // path length of the vehicle
  double min_field_m = kInf;      // smallest field distance at the vehicle
  double start_field_m = 0;
  double min_true_clearance_m = kInf;
  std::uint64_t slides = 0, brakes = 0;
  Eigen::Vector3d end = Eigen::Vector3d::Zero();
};

SlideRun flyAtTrunk(double slide_speed_mps, const Eigen::Vector3d& start,
                    const Eigen::Vector3d& goal) {
  // A 0.3 m trunk at the origin; the follower's guard treats the exact field as a 1 m map
  // (required field clearance 0.35 + 1.17 m), so a vehicle 1.2 m from the bark is inside it.
  const PrimitiveField trunk = truthOf({Cylinder{Eigen::Vector2d(0, 0), 0.3, -50, 50}});
  TrajectoryFollower::Config cfg;
  cfg.slide_speed_mps = slide_speed_mps;
  TrajectoryFollower follower(cfg);
  Vehicle veh;
  veh.p = start;
  SlideRun out;
  out.start_field_m = trunk.distance(start);
  Trajectory traj;
  Eigen::Vector3d q0 = start;
  const double dt = cfg.period_s();
  for (int k = 0; k < 500; ++k) {  // 10 s
    const double t = k * dt;
    if (k % 10 == 0) {
      traj = lineTowards(veh.p, goal, 3.0, t);
      q0 = veh.p;
    }
    VehicleState s;
    s.position_W = veh.p;
    s.velocity_W = veh.v;
    const auto r = follower.update(t, s, &traj, &trunk, &q0);
    veh.apply(r.setpoint);
    const Eigen::Vector3d before = veh.p;
    veh.step(dt);
    out.travelled_m += (veh.p - before).norm();
    const double f = trunk.distance(veh.p);
    out.min_field_m = std::min(out.min_field_m, f);
    out.min_true_clearance_m = std::min(out.min_true_clearance_m, f);
  }
  out.slides = follower.stats().count(FollowStatus::kGuardSlide);
  out.brakes = follower.stats().count(FollowStatus::kGuardBrake);
  out.end = veh.p;
  return out;
}

TEST(GuardSlide, AVehicleInsideTheClearanceNextToATrunkSlidesOutInsteadOfFreezing) {
  // At rest 1.2 m from the bark, the goal behind the trunk and slightly to the side: every
  // plan points mostly into the trunk.
  const Eigen::Vector3d start(1.5, 0.2, 5), goal(-10, 1.0, 5);
  const SlideRun frozen = flyAtTrunk(0.0, start, goal);
  EXPECT_LT(frozen.travelled_m, 0.3) << "without the slide the guard holds the vehicle";
  const SlideRun slid = flyAtTrunk(0.5, start, goal);
  EXPECT_GT(slid.slides, 0u);
  EXPECT_GT(slid.travelled_m, 2.0);
  // It stays clear of the trunk. (Not "never closer than the start": each slide is checked
  // that way, but between slides the guard lets the plan's setpoints through whenever the
  // current motion's stop does not get closer, and the vehicle turns towards the plan within
  // the latency: measured 1.02 m of field distance against 1.16 m at the start.)
  EXPECT_GE(slid.min_true_clearance_m, kRadius + 0.5);
  // ... and it got round: past the trunk's side towards the goal.
  EXPECT_LT(slid.end.x(), 1.0);
}

TEST(GuardSlide, AVehicleAtRestJustOutsideTheClearanceIsNotFrozen) {
  // At rest 0.07 m outside the required field clearance of the trunk: too close for any stop
  // from rest to be proven (its ball grows at 3 m per metre), not close enough to be "inside".
  // forest_biker.yaml froze there for 50 s (every tick a brake, no slide) before the guard
  // fell back to the recovery rule in that band.
  const TrajectoryFollower::Config cfg;
  const double required = StoppingGuard(cfg.guard).requiredClearance();
  const Eigen::Vector3d start(0.3 + required + 0.07, 0.2, 5), goal(-10, 1.0, 5);
  const SlideRun run = flyAtTrunk(0.5, start, goal);
  EXPECT_GT(run.travelled_m, 2.0) << "brakes " << run.brakes << ", slides " << run.slides;
  EXPECT_LT(run.end.x(), 1.0);
  EXPECT_GE(run.min_true_clearance_m, kRadius + 0.5);
}

TEST(GuardSlide, APlanStraightIntoAWallStillBrakes) {
  // Head-on into a wall, outside the required clearance: no sideways component to slide
  // along, so the guard brakes and the vehicle stays clear.
  const PrimitiveField wall = wallAtX(3.0);
  TrajectoryFollower follower;
  Vehicle veh;
  veh.p = Eigen::Vector3d(0, 0, 5);
  double min_gap = kInf;
  for (int k = 0; k < 300; ++k) {
    const double t = k * 0.02;
    Trajectory traj;
    traj = lineTowards(veh.p, Eigen::Vector3d(10, 0, 5), 3.0, t);
    const Eigen::Vector3d q0 = veh.p;
    VehicleState s;
    s.position_W = veh.p;
    s.velocity_W = veh.v;
    veh.apply(follower.update(t, s, &traj, &wall, &q0).setpoint);
    veh.step(0.02);
    min_gap = std::min(min_gap, wall.distance(veh.p));
  }
  EXPECT_EQ(follower.stats().count(FollowStatus::kGuardSlide), 0u);
  EXPECT_GE(min_gap, kRadius);
  EXPECT_LT(std::abs(veh.p.y()), 1e-6);
}

// Known free space one voxel thick at start-up: a drone hovering at a voxel centre's height,
// the LiDAR (+-15 deg) has not seen the ground below it nor the space above, so unknown space
// (an obstacle to the gate) lies 1.0 m below and 1.1 m above. A held-out scenario started at
// 4.5 m (a voxel centre) held at its start for the whole 80 s run: every plan dipped 2-3 cm
// (its shot height), so each setpoint and segment read closer than the vehicle's own 1.0 m and
// the gate held; the guard never ran, so its slide did not either.
struct ThinLayer : SignedDistanceField {
  double distance(const Eigen::Vector3d& p, Eigen::Vector3d* gradient) const override {
    const double below = p.z() - 3.5, above = 5.6 - p.z();
    if (gradient != nullptr) *gradient = Eigen::Vector3d(0, 0, below <= above ? 1.0 : -1.0);
    return std::min(below, above);
  }
};

TEST(GuardSlide, AVehicleInAOneVoxelLayerOfKnownSpaceIsNotHeldForGood) {
  const ThinLayer layer;
  TrajectoryFollower::Config cfg;
  cfg.safety_margin_m = 1.0;  // the flight default (runtime)
  TrajectoryFollower follower(cfg);
  Vehicle veh;
  veh.p = Eigen::Vector3d(0, 0, 4.5);
  const double start_field = layer.distance(veh.p, nullptr);
  double min_field = kInf;
  Trajectory traj;
  Eigen::Vector3d q0 = veh.p;
  const double dt = cfg.period_s();
  for (int k = 0; k < 500; ++k) {  // 10 s
    const double t = k * dt;
    if (k % 10 == 0) {  // the plan: towards a goal 20 m ahead and 3 cm lower
      traj = lineTowards(veh.p, Eigen::Vector3d(veh.p.x() + 20, 0, 4.47), 3.0, t);
      q0 = veh.p;
    }
    VehicleState s;
    s.position_W = veh.p;
    s.velocity_W = veh.v;
    veh.apply(follower.update(t, s, &traj, &layer, &q0).setpoint);
    veh.step(dt);
    min_field = std::min(min_field, layer.distance(veh.p, nullptr));
  }
  EXPECT_GT(veh.p.x(), 2.0) << "holds " << follower.stats().holds() << ", slides "
                            << follower.stats().count(FollowStatus::kGuardSlide);
  EXPECT_GT(follower.stats().count(FollowStatus::kGuardSlide), 0u);
  // Never deeper into the unknown than the start (each slide keeps the field >= its start).
  EXPECT_GE(min_field, start_field - 0.02);
}

}  // namespace
}  // namespace cinepilot::control
