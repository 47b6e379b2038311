#include "cinepilot/planning/planning_problem.hpp"

#include <stdexcept>

#include "cinepilot/planning/actor_standoff.hpp"
#include "cinepilot/planning/shot_quality.hpp"
#include "cinepilot/planning/speed_limit.hpp"

namespace cinepilot::planning {
namespace {

const PlannerConfig& checked(const PlannerConfig& config) {
  if (auto error = config.validate()) throw std::invalid_argument(*error);
  return config;
}

}  // namespace

PlanningProblem::PlanningProblem(const PlannerConfig& config)
    : config_(checked(config)),
      smoothness_(config.n, config.dt, config.alpha, config.start_velocity_continuity),
      obstacle_(ObstacleCostConfig{config.epsilon_obstacle_m, config.obstacle_samples_per_segment,
                                   config.dt, config.obstacle_inflation_m,
                                   config.obstacle_sample_spacing_m}),
      occlusion_(OcclusionCostConfig{config.epsilon_occlusion_m, config.occlusion_samples,
                                     config.actor_clearance_m, config.dt}) {}

void PlanningProblem::setData(const Eigen::Vector3d& start, const Eigen::MatrixX4d& actor,
                              const Eigen::MatrixX3d& viewpoints, const SignedDistanceField& map,
                              const Eigen::Vector3d& start_velocity) {
  start_ = start;
  start_velocity_ = start_velocity;
  actor_xyz_ = actor.leftCols<3>();
  viewpoints_ = viewpoints;
  standoff_m_ = standoffPerWaypoint(viewpoints_, actor_xyz_, config_.actor_standoff_m);
  map_ = &map;
  obstacle_scale_ = 1.0;
}

double PlanningProblem::evaluate(const Eigen::MatrixX3d& Q, CostTerms* terms,
                                 Eigen::MatrixX3d* gradient, double* min_clearance) {
  const bool with_grad = gradient != nullptr;
  CostTerms t;
  t.smooth = smoothness_.evaluate(Q, start_, with_grad ? &g_smooth_ : nullptr, start_velocity_);
  t.shot = ShotQualityCost::evaluate(Q, viewpoints_, with_grad ? &g_shot_ : nullptr);
  t.obstacle =
      config_.lambda_obstacle > 0 || min_clearance != nullptr
          ? obstacle_.evaluate(Q, start_, *map_, with_grad ? &g_obs_ : nullptr, min_clearance)
          : 0.0;
  t.occlusion = config_.lambda_occlusion > 0
                    ? occlusion_.evaluate(Q, actor_xyz_, *map_, with_grad ? &g_occ_ : nullptr)
                    : 0.0;
  t.speed = config_.lambda_speed > 0 ? speedLimitCost(Q, start_, config_.dt, config_.max_speed_mps,
                                                      with_grad ? &g_speed_ : nullptr)
                                     : 0.0;
  t.standoff = config_.lambda_standoff > 0 ? actorStandoffCost(Q, actor_xyz_, standoff_m_,
                                                               with_grad ? &g_standoff_ : nullptr)
                                           : 0.0;
  const double lambda_obstacle = obstacle_scale_ * config_.lambda_obstacle;
  t.total = t.smooth + config_.lambda_shot * t.shot + lambda_obstacle * t.obstacle +
            config_.lambda_occlusion * t.occlusion + config_.lambda_speed * t.speed +
            config_.lambda_standoff * t.standoff;
  if (with_grad) {
    gradient->resize(Q.rows(), 3);
    *gradient = g_smooth_ + config_.lambda_shot * g_shot_;
    if (config_.lambda_obstacle > 0) *gradient += lambda_obstacle * g_obs_;
    if (config_.lambda_occlusion > 0) *gradient += config_.lambda_occlusion * g_occ_;
    if (config_.lambda_speed > 0) *gradient += config_.lambda_speed * g_speed_;
    if (config_.lambda_standoff > 0) *gradient += config_.lambda_standoff * g_standoff_;
  }
  if (terms != nullptr) *terms = t;
  return t.total;
}

bool PlanningProblem::pathCertifiedClear(const Eigen::MatrixX3d& Q) {
  return obstacle_.pathCertifiedClear(Q, start_, *map_);
}

Eigen::MatrixX3d PlanningProblem::quadraticLinearTerm() const {
  const double inv = 1.0 / (config_.n - 1);
  return (smoothness_.linearTerm(start_, start_velocity_) - config_.lambda_shot * viewpoints_) *
         inv;
}

}  // namespace cinepilot::planning
