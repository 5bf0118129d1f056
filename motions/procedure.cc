#include "motions/procedure.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>

#include "core/option_check.h"
#include "estimator/closed_form.h"
#include "estimator/motion_analysis.h"
#include "glog/logging.h"

namespace beamcal {

const char* PlanKindName(PlanKind kind) { return kind == PlanKind::kPaper ? "paper" : "minimal"; }

StatusOr<PlanKind> ParsePlanKind(const std::string& name) {
  if (name == "paper") return PlanKind::kPaper;
  if (name == "minimal") return PlanKind::kMinimal;
  return Status::InvalidInput("unknown plan \"" + name + "\" (paper, minimal)");
}

Status ProcedureOptions::Check() const {
  return OptionCheck("ProcedureOptions")
      .Greater("sigma_factor", sigma_factor, 0.0)
      .AtLeast("clearance_mm", clearance_mm, 0.0)
      .AtLeast("travel_margin_mm", travel_margin_mm, 0.0)
      .Greater("max_tilt_deg", max_tilt_deg, 0.0)
      .Less("max_tilt_deg", max_tilt_deg, 90.0)
      .Greater("min_search_radius_mm", min_search_radius_mm, 0.0)
      .AtLeast("max_search_radius_mm", max_search_radius_mm, min_search_radius_mm)
      .Greater("min_search_height_mm", min_search_height_mm, 0.0)
      .AtLeast("max_search_height_mm", max_search_height_mm, min_search_height_mm)
      .AtLeast("max_reached_error_mm", max_reached_error_mm, 0.0)
      .AtLeast("max_reached_error_deg", max_reached_error_deg, 0.0)
      .Greater("start_search_radius_mm", start_search_radius_mm, 0.0)
      .Greater("start_search_height_mm", start_search_height_mm, 0.0)
      .Greater("translation_mm", translation_mm, 0.0)
      .Greater("first_arc_step_deg", first_arc_step_deg, 0.0)
      .AtLeast("arc_points", arc_points, 3)
      .Greater("probe_tilt_deg", probe_tilt_deg, 0.0)
      .AtLeast("circle_points", circle_points, 3)
      .Greater("target_mm", target_mm, 0.0)
      .Greater("target_margin", target_margin, 0.0)
      .AtMost("target_margin", target_margin, 1.0)
      .AtLeast("max_robot_poses", max_robot_poses, 2)
      .AtLeast("max_locates_per_pose", max_locates_per_pose, 1)
      .Member("prior", prior.Check())
      .Member("locate", locate.Check());
}

namespace {

std::string Number(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.3g", v);
  return buffer;
}

}  // namespace

Status CheckReachedPose(const Pose& commanded, const Pose& reached, const std::string& stage,
                        const ProcedureOptions& options) {
  const double off_mm = (reached.translation - commanded.translation).norm();
  const double off_deg = RotationErrorDeg(reached.rotation, commanded.rotation);
  if (off_mm <= options.max_reached_error_mm && off_deg <= options.max_reached_error_deg)
    return Status::Ok();
  return Status::Failed(
      "the robot reached the " + stage + " pose " + Number(off_mm) + " mm and " + Number(off_deg) +
      " deg from the commanded one (limits " + Number(options.max_reached_error_mm) + " mm, " +
      Number(options.max_reached_error_deg) + " deg): stopping before the next move");
}

Status ApproachPose(Cell* cell, double beams_below, const Eigen::Vector2d& crossing_xy,
                    const Pose& flange, const std::string& stage, const ProcedureOptions& options,
                    const std::function<Status(ExecutedStep)>& record) {
  auto move_sensor = [&](const SensorAxes& q) {
    const SensorAxes now = cell->Axes();
    if (now.x == q.x && now.y == q.y && now.z == q.z && now.theta_deg == q.theta_deg)
      return Status::Ok();
    BEAMCAL_RETURN_IF_ERROR(
        cell->MoveAxes(q).WithPrefix("sensor move before the " + stage + " pose"));
    ExecutedStep step;
    step.kind = ExecutedStep::Kind::kMoveSensor;
    step.stage = stage;
    step.axes = q;
    return record(std::move(step));
  };
  SensorAxes q = cell->Axes();
  q.z = std::max(std::min(beams_below, q.z), cell->sensor().travel.z.min);
  BEAMCAL_RETURN_IF_ERROR(move_sensor(q));
  q.x = crossing_xy.x();
  q.y = crossing_xy.y();
  BEAMCAL_RETURN_IF_ERROR(move_sensor(q));
  BEAMCAL_RETURN_IF_ERROR(
      cell->MoveFlange(flange).WithPrefix("the cell refused the " + stage + " move"));
  const Pose reached = cell->FlangePose();
  BEAMCAL_RETURN_IF_ERROR(CheckReachedPose(flange, reached, stage, options));
  ExecutedStep step;
  step.kind = ExecutedStep::Kind::kMoveFlange;
  step.stage = stage;
  step.flange = reached;
  return record(std::move(step));
}

Status CheckLoggedObservation(const Observation& logged, size_t index, const std::string& tool,
                              const Pose* commanded, const std::string& stage,
                              const ProcedureOptions& options) {
  const std::string which = "logged observation " + std::to_string(index) + " (id \"" + logged.id +
                            "\", stage " + (logged.stage.empty() ? "none" : logged.stage) + ")";
  if (logged.tool != tool)
    return Status::InvalidInput(which + " is of tool \"" + logged.tool + "\"; the plan runs \"" +
                                tool + "\": the log is not this plan's");
  if (!logged.tcp_in_sensor)
    return Status::InvalidInput(which + " has no tcp_S; a resumed run needs located TCPs");
  if (!commanded) return Status::Ok();
  const double off_mm = (logged.base_from_flange.translation - commanded->translation).norm();
  const double off_deg = RotationErrorDeg(logged.base_from_flange.rotation, commanded->rotation);
  if (off_mm <= options.max_reached_error_mm && off_deg <= options.max_reached_error_deg)
    return Status::Ok();
  return Status::InvalidInput(which + " was taken " + Number(off_mm) + " mm and " +
                              Number(off_deg) + " deg from the " + stage +
                              " pose the plan commands now: the log is of another plan, "
                              "other options or another cell, and cannot be resumed");
}

namespace {

// A robot pose to visit and how often to locate the TCP there.
struct PoseTarget {
  Pose flange;
  std::string stage;
  int locates = 1;
};

// The TCP at a candidate flange pose as the planner sees it.
struct Prediction {
  Eigen::Vector3d tcp = Eigen::Vector3d::Zero();  // In {S}.
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  Eigen::Vector3d sigma = Eigen::Vector3d::Zero();
  bool feasible = false;
  std::string why;  // When not feasible.
};

Pose RotatedAbout(const Pose& flange, const Eigen::Matrix3d& rotation,
                  const Eigen::Vector3d& point_in_base) {
  // x -> Q (x - c) + c applied to the flange frame.
  return Pose(Eigen::Quaterniond(rotation) * flange.rotation,
              rotation * (flange.translation - point_in_base) + point_in_base);
}

Eigen::Matrix3d AxisAngle(const Eigen::Vector3d& axis, double angle_deg) {
  return Eigen::AngleAxisd(angle_deg * kDegToRad, axis.normalized()).toRotationMatrix();
}

class Executor {
 public:
  Executor(Cell* cell, const Session& session, const ProcedureOptions& options,
           ProcedureObserver* observer)
      : cell_(cell),
        options_(options),
        observer_(observer),
        model_(session, options.prior),
        logged_(session.observations) {
    result_.session = session;
    result_.session.observations.clear();
    radius_ = session.tools[tool_].radius + 0.5 * session.sensor.beam_width;
  }

  const PlanningModel& model() const { return model_; }
  ProcedureResult& result() { return result_; }
  int tool() const { return tool_; }
  int poses() const { return result_.robot_poses; }
  const Pose& flange() const { return flange_; }
  const Observation& first() const { return result_.session.observations.front(); }
  const Session& session() const { return result_.session; }
  // Whether logged observations remain to be replayed.
  bool Replaying() const { return result_.session.observations.size() < logged_.size(); }

  Prediction Predict(const Pose& flange) const {
    Prediction p;
    p.tcp = model_.PredictTcp(flange, tool_);
    p.covariance = model_.TcpCovariance(flange, tool_);
    p.sigma = p.covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
    const double k = options_.sigma_factor;
    const Travel& travel = result_.session.sensor.travel;
    const double margin = options_.travel_margin_mm;
    const double tilt = ShankTiltDeg(flange);
    const double planar = k * std::max(p.sigma.x(), p.sigma.y());
    if (tilt > options_.max_tilt_deg && ToolDirectionKnown()) {
      p.why = "the tool would lean " + std::to_string(tilt) + " deg from the sensor's z axis";
    } else if (p.tcp.x() - k * p.sigma.x() < travel.x.min + margin ||
               p.tcp.x() + k * p.sigma.x() > travel.x.max - margin ||
               p.tcp.y() - k * p.sigma.y() < travel.y.min + margin ||
               p.tcp.y() + k * p.sigma.y() > travel.y.max - margin) {
      p.why = "the TCP could leave the planar travel";
    } else if (LoweredZ(p) < travel.z.min || p.tcp.z() - radius_ + k * p.sigma.z() > travel.z.max) {
      p.why = "the TCP height is outside what the z travel can reach";
    } else if (planar > options_.max_search_radius_mm) {
      p.why = "the TCP is predicted only to " + std::to_string(planar) + " mm (k sigma) planar";
    } else if (k * p.sigma.z() + options_.clearance_mm > options_.max_search_height_mm) {
      p.why = "the TCP height is predicted only to " + std::to_string(k * p.sigma.z()) +
              " mm (k sigma)";
    } else {
      p.feasible = true;
    }
    return p;
  }

  // Tilt of the shank (TCP -> flange origin) from the sensor's z axis at
  // `flange`, by the estimate, deg.
  double ShankTiltDeg(const Pose& flange) const {
    const Eigen::Vector3d shank_in_base =
        flange.translation - flange * model_.estimate().tcp_in_flange[tool_];
    const Eigen::Vector3d shank =
        model_.estimate().base_from_sensor.rotation.conjugate() * shank_in_base.normalized();
    return std::acos(std::clamp(shank.z(), -1.0, 1.0)) * kRadToDeg;
  }

  // The first locate, where the cell starts: a blind search.
  Status LocateStart() {
    ++result_.robot_poses;
    const Prediction none;
    if (Replaying()) return Replay(cell_->FlangePose(), "start", none, /*check_pose=*/false);
    flange_ = cell_->FlangePose();
    LocateRequest request;
    request.search_radius_mm = options_.start_search_radius_mm;
    request.search_height_mm = options_.start_search_height_mm;
    request.two_way = options_.two_way;
    return LocateAndRecord(request, "start", none, /*check_innovation=*/false);
  }

  Status Execute(const PoseTarget& target) {
    const Prediction p = Predict(target.flange);
    if (!p.feasible)
      return Status::Failed("planned " + target.stage + " pose refused before the move: " + p.why);
    // The search covers k + 2 sigma (the limit of the innovation gate): it
    // costs no time (the sweeps see the whole circle), it only bounds how far
    // from its prediction a TCP is accepted.
    const double k = options_.sigma_factor + 2.0;
    LocateRequest request;
    request.expected_tcp_in_sensor = p.tcp;
    request.search_radius_mm =
        std::clamp(k * std::max(p.sigma.x(), p.sigma.y()) + 1.0, options_.min_search_radius_mm,
                   options_.max_search_radius_mm);
    request.search_height_mm =
        std::clamp(k * p.sigma.z() + options_.clearance_mm + 1.0, options_.min_search_height_mm,
                   options_.max_search_height_mm);
    request.two_way = options_.two_way;
    bool moved = false;
    for (int i = 0; i < target.locates; ++i) {
      if (Replaying()) {
        if (i == 0) ++result_.robot_poses;
        BEAMCAL_RETURN_IF_ERROR(Replay(target.flange, target.stage, p, /*check_pose=*/true));
      } else {
        // A resumed run may have replayed the first locates at this pose, and
        // the robot may have been moved since: the move comes before the
        // first new locate.
        if (!moved) {
          BEAMCAL_RETURN_IF_ERROR(MoveTo(target, p));
          if (i == 0) ++result_.robot_poses;
          moved = true;
        }
        BEAMCAL_RETURN_IF_ERROR(
            LocateAndRecord(request, target.stage, p, /*check_innovation=*/i == 0));
      }
      // Repeats start from where the TCP was found.
      request.expected_tcp_in_sensor = *result_.session.observations.back().tcp_in_sensor;
      request.search_radius_mm = options_.min_search_radius_mm;
      request.search_height_mm = options_.min_search_height_mm;
    }
    return Status::Ok();
  }

  void Finish() {
    result_.cycle_time_s = cell_->ElapsedSeconds();
    result_.estimate = model_.estimate();
    const Eigen::MatrixXd& info = model_.data_information();
    // Eigenvalues only: the same values as with the eigenvectors, at a
    // fraction of the cost.
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(info, Eigen::EigenvaluesOnly);
    if (eig.eigenvalues().minCoeff() > 1e-12 * std::max(1.0, eig.eigenvalues().maxCoeff())) {
      result_.predicted_covariance = info.inverse();
      const int t = model_.OffsetIndex(tool_);
      result_.predicted_tool_p95_mm =
          NormQuantile95(result_.predicted_covariance.block<3, 3>(t, t));
    } else {
      result_.predicted_tool_p95_mm = INFINITY;
    }
  }

  // Predicted p95 of |dt| with `extra` information added to the data's.
  double ToolP95(const Eigen::MatrixXd& extra) const {
    const Eigen::MatrixXd info = model_.data_information() + extra;
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(info, Eigen::EigenvaluesOnly);
    if (!(eig.eigenvalues().minCoeff() > 1e-9 * std::max(1.0, eig.eigenvalues().maxCoeff())))
      return INFINITY;
    const int t = model_.OffsetIndex(tool_);
    return NormQuantile95(info.inverse().block<3, 3>(t, t));
  }

 private:
  // Whether the tool's direction is known well enough (10 deg at k sigma)
  // for the tilt limit to mean anything: translations alone leave it open.
  bool ToolDirectionKnown() const {
    const int t = model_.OffsetIndex(tool_);
    if (t < 0) return true;
    const Eigen::Matrix3d cov = model_.PosteriorCovariance().block<3, 3>(t, t);
    const double sigma =
        std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues().maxCoeff());
    return options_.sigma_factor * sigma <
           10.0 * kDegToRad * model_.estimate().tcp_in_flange[tool_].norm();
  }

  // Whether predictions are in their linear regime: with the sensor rotation
  // known to a few degrees the second-order terms of a move are negligible
  // against its predicted sigma (before the first translation the yaw is
  // unknown and they are not).
  bool Linear() const {
    const Eigen::Matrix3d rotation =
        4.0 * model_.PosteriorCovariance().topLeftCorner<3, 3>();  // Full angles.
    return std::sqrt(
               Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(rotation).eigenvalues().maxCoeff()) <
           3.0 * kDegToRad;
  }

  double LoweredZ(const Prediction& p) const {
    return p.tcp.z() - radius_ - options_.clearance_mm - options_.sigma_factor * p.sigma.z();
  }

  // Lowers the beam plane below both the tool where it is and where it goes,
  // by k sigma of the prediction (the paper's Fig. 12 rule), brings R's
  // origin under the predicted TCP, and moves the flange; then checks that
  // the robot went where it was told.
  Status MoveTo(const PoseTarget& target, const Prediction& p) {
    const Eigen::Vector3d here = model_.PredictTcp(cell_->FlangePose(), tool_);
    BEAMCAL_RETURN_IF_ERROR(
        ApproachPose(cell_, std::min(LoweredZ(p), here.z() - radius_ - options_.clearance_mm),
                     p.tcp.head<2>(), target.flange, target.stage, options_,
                     [this](ExecutedStep step) { return Record(std::move(step)); }));
    flange_ = cell_->FlangePose();
    return Status::Ok();
  }

  Status LocateAndRecord(const LocateRequest& request, const std::string& stage,
                         const Prediction& p, bool check_innovation) {
    const LocateResult located =
        LocateOn(cell_, result_.session.tools[tool_].radius, request, options_.locate);
    if (!located.ok())
      return Status::Failed("locating the TCP at the " + stage + " pose: " + located.message);
    const Eigen::Vector3d innovation = located.tcp_in_sensor - p.tcp;
    if (check_innovation && Linear()) {
      // A TCP far outside its prediction means the estimate is wrong: stop
      // before the next move relies on it.
      const Eigen::Matrix3d s = p.covariance + model_.NoiseCovariance(flange_, tool_);
      const double d2 = innovation.dot(s.ldlt().solve(innovation));
      const double limit = options_.sigma_factor + 2.0;
      if (d2 > limit * limit * 3.0)
        return Status::Failed(
            "the TCP was located " + std::to_string(innovation.norm()) +
            " mm from its prediction at the " + stage +
            " pose, beyond what the estimate allows: stopping before the next move");
    }
    StatusOr<Observation> o = ObservationFromLocate(
        located, flange_, stage + "-" + std::to_string(result_.session.observations.size()),
        result_.session.tools[tool_].name, stage);
    if (!o.ok()) return o.status();
    ExecutedStep step;
    step.duration_s = located.duration_s;
    return Add(std::move(*o), p, std::move(step));
  }

  // The next logged observation in place of a locate at `flange`: it must be
  // of the mounted tool, with a located TCP, at the pose the plan commands
  // now (to the reached-pose tolerance; the log holds the reached pose).
  Status Replay(const Pose& flange, const std::string& stage, const Prediction& p,
                bool check_pose) {
    const size_t index = result_.session.observations.size();
    Observation o = logged_[index];
    BEAMCAL_RETURN_IF_ERROR(CheckLoggedObservation(o, index, result_.session.tools[tool_].name,
                                                   check_pose ? &flange : nullptr, stage,
                                                   options_));
    flange_ = o.base_from_flange;
    ExecutedStep step;
    step.replayed = true;
    return Add(std::move(o), p, std::move(step));
  }

  // Adds an observation to the session and the model, and reports it.
  Status Add(Observation o, const Prediction& p, ExecutedStep step) {
    step.kind = ExecutedStep::Kind::kLocate;
    step.stage = o.stage;
    step.flange = o.base_from_flange;
    step.axes = o.axes.value_or(SensorAxes());
    step.predicted_tcp = p.tcp;
    step.predicted_sigma = p.sigma;
    step.located_tcp = *o.tcp_in_sensor;
    ++result_.locates;
    result_.session.observations.push_back(std::move(o));
    BEAMCAL_RETURN_IF_ERROR(model_.Update(result_.session));
    const int n = model_.num_tangent();
    step.predicted_tool_p95_mm = ToolP95(Eigen::MatrixXd::Zero(n, n));
    return Record(std::move(step));
  }

  Status Record(ExecutedStep step) {
    result_.steps.push_back(std::move(step));
    return observer_ ? observer_->OnStep(result_.steps.back(), result_) : Status::Ok();
  }

  Cell* cell_;
  const ProcedureOptions options_;
  ProcedureObserver* observer_;
  PlanningModel model_;
  const std::vector<Observation> logged_;  // Of the session given: replayed first.
  ProcedureResult result_;
  int tool_ = 0;  // The mounted tool, the first; RunProcedure checks its offset is unknown.
  double radius_ = 0.0;
  Pose flange_;
};

// Plans the next pose from the executor's state; nullopt when done.
class Strategy {
 public:
  virtual ~Strategy() = default;
  virtual StatusOr<std::optional<PoseTarget>> Next(const Executor& e) = 0;
};

// The largest of `steps` (tried in order) whose pose make(step) is feasible;
// otherwise *why says why the smallest was not.
template <typename Make>
std::optional<PoseTarget> FirstFeasible(const Executor& e, const std::vector<double>& steps,
                                        Make make, const std::string& stage, std::string* why) {
  for (double s : steps) {
    const Pose pose = make(s);
    const Prediction p = e.Predict(pose);
    if (p.feasible) return PoseTarget{pose, stage, 1};
    *why = p.why;
  }
  return std::nullopt;
}

std::vector<double> Shrinking(double first, double smallest) {
  std::vector<double> s;
  for (double v = first; v >= smallest * 0.999; v *= 0.6) s.push_back(v);
  return s;
}

class PaperPlan : public Strategy {
 public:
  explicit PaperPlan(const ProcedureOptions& options) : options_(options) {}

  StatusOr<std::optional<PoseTarget>> Next(const Executor& e) override {
    const Pose& now = e.flange();
    std::string why;
    switch (phase_) {
      case Phase::kTilt:
      case Phase::kRotate: {
        // Planar translation in the xz-plane of {B}, then axial along y_B.
        // While the sensor's yaw is unknown a full translation cannot be
        // predicted well enough: a shorter one along the same direction
        // comes first, and the full one is tried again after it.
        // Of the two signs, the one that moves the TCP towards the middle of
        // the travel (where the arc has room on both sides).
        const bool tilt = phase_ == Phase::kTilt;
        Eigen::Vector3d direction =
            tilt ? Eigen::Vector3d(0.8, 0.0, 0.6) : Eigen::Vector3d::UnitY();
        const Eigen::Vector3d mirrored =
            tilt ? Eigen::Vector3d(-0.8, 0.0, 0.6) : Eigen::Vector3d(-direction);
        auto planar_distance = [&](const Eigen::Vector3d& d) {
          return e.model()
              .PredictTcp(Pose(now.rotation, now.translation + options_.translation_mm * d),
                          e.tool())
              .head<2>()
              .norm();
        };
        if (planar_distance(mirrored) < planar_distance(direction)) direction = mirrored;
        auto target = FirstFeasible(
            e, Shrinking(options_.translation_mm, 1.0),
            [&](double s) { return Pose(now.rotation, now.translation + s * direction); },
            tilt ? "tilt" : "rotate", &why);
        if (!target) return Fail(tilt ? "planar translation" : "axial translation", why);
        const bool full = (target->flange.translation - now.translation).norm() >=
                          0.999 * options_.translation_mm;
        if (full || ++probes_ > 3) {
          phase_ = tilt ? Phase::kRotate : Phase::kArcFirst;
          probes_ = 0;
        }
        return std::optional<PoseTarget>(target);
      }
      case Phase::kArcFirst: {
        arc_center_ = now;
        auto target = FirstFeasible(
            e, Shrinking(options_.first_arc_step_deg, 0.2), [&](double a) { return ArcPose(a); },
            "arc", &why);
        if (!target) return Fail("first arc step", why);
        done_angles_ = {0.0, AngleOf(target->flange)};
        phase_ = Phase::kArc;
        return std::optional<PoseTarget>(target);
      }
      case Phase::kArc: {
        if (!arc_planned_) PlanArc(e);
        while (arc_next_ < arc_angles_.size()) {
          const double a = arc_angles_[arc_next_++];
          const Pose pose = ArcPose(a);
          if (e.Predict(pose).feasible)
            return std::optional<PoseTarget>(PoseTarget{pose, "arc", 1});
        }
        phase_ = Phase::kProbe;
        return Next(e);
      }
      case Phase::kProbe:
      case Phase::kReorient: {
        // Rotate the flange about the estimated TCP until the tool hangs
        // vertical, and bring the TCP to the middle of the travel (the arc
        // left it at the travel's edge). The first step is small: before it,
        // t_z is known only as well as the prior.
        const bool probe = phase_ == Phase::kProbe;
        const CalibrationParameters& x = e.model().estimate();
        const Eigen::Vector3d tool = ReorientationTool(e);
        const Eigen::Vector3d tool_in_base = now.rotation * tool;
        const Eigen::Vector3d down = -Eigen::Vector3d::UnitZ();
        double full_deg =
            std::acos(std::clamp(tool_in_base.normalized().dot(down), -1.0, 1.0)) * kRadToDeg;
        Eigen::Vector3d axis = tool_in_base.cross(down);
        if (full_deg < kMinReorientationDeg) {
          // The tool hangs nearly vertical already: tilt it instead, so that
          // the second arc family has another orientation (the height needs
          // it; the arcs' circles then swap sizes).
          axis = Eigen::Vector3d::UnitX();
          full_deg = kTiltInsteadDeg;
        }
        const Eigen::Vector3d tcp_in_base = now * tool;
        Eigen::Vector3d centre = x.base_from_sensor.Inverse() * tcp_in_base;
        centre.x() = 0.0;
        centre.y() = 0.0;
        const Eigen::Vector3d shift = x.base_from_sensor * centre - tcp_in_base;
        auto make = [&](double angle) {
          Pose p = RotatedAbout(now, AxisAngle(axis, angle), tcp_in_base);
          p.translation += shift;
          return p;
        };
        std::optional<PoseTarget> target;
        if (probe) {
          target = FirstFeasible(e, Shrinking(std::min(options_.probe_tilt_deg, full_deg), 0.2),
                                 make, "reorient", &why);
        } else {
          target = FirstFeasible(e, {full_deg}, make, "reorient", &why);
        }
        if (!target) return Fail(probe ? "first reorientation step" : "reorientation", why);
        phase_ = probe ? Phase::kReorient : Phase::kCircle;
        return std::optional<PoseTarget>(target);
      }
      case Phase::kCircle: {
        if (circle_next_ == 0) circle_center_ = now;
        while (++circle_next_ < options_.circle_points) {
          const double a = 360.0 * circle_next_ / options_.circle_points;
          const Pose pose = AboutVertical(circle_center_, a);
          if (e.Predict(pose).feasible)
            return std::optional<PoseTarget>(PoseTarget{pose, "circle", 1});
        }
        phase_ = Phase::kDone;
        return std::optional<PoseTarget>();
      }
      case Phase::kDone:
        break;
    }
    return std::optional<PoseTarget>();
  }

 private:
  enum class Phase { kTilt, kRotate, kArcFirst, kArc, kProbe, kReorient, kCircle, kDone };
  static constexpr double kMinReorientationDeg = 10.0;
  static constexpr double kTiltInsteadDeg = 15.0;

  // `center` turned about the vertical through its origin (arcs and the circle).
  static Pose AboutVertical(const Pose& center, double angle_deg) {
    return Pose(Eigen::Quaterniond(RotZ(angle_deg * kDegToRad)) * center.rotation,
                center.translation);
  }
  Pose ArcPose(double angle_deg) const { return AboutVertical(arc_center_, angle_deg); }
  double AngleOf(const Pose& p) const {
    return LogSO3((p.rotation * arc_center_.rotation.conjugate()).toRotationMatrix()).z() *
           kRadToDeg;
  }

  // The arc as wide as the travel allows: the angles whose predicted TCP is
  // feasible, found outwards in small steps, then spread evenly.
  void PlanArc(const Executor& e) {
    arc_planned_ = true;
    constexpr double kStep = 0.25, kLimit = 90.0;
    double hi = done_angles_.back(), lo = 0.0;
    while (hi + kStep <= kLimit && e.Predict(ArcPose(hi + kStep)).feasible) hi += kStep;
    while (lo - kStep >= -kLimit && e.Predict(ArcPose(lo - kStep)).feasible) lo -= kStep;
    const int n = options_.arc_points;
    std::vector<double> up, down;
    for (int i = 0; i < n; ++i) {
      const double a = lo + (hi - lo) * i / (n - 1);
      bool near_done = false;
      for (double d : done_angles_)
        near_done = near_done || std::abs(a - d) < 0.5 * (hi - lo) / (n - 1);
      if (near_done) continue;
      (a > 0.0 ? up : down).push_back(a);
    }
    // Up from the current angle to the top, then the negative side from its
    // far end back towards zero.
    std::sort(up.begin(), up.end());
    std::sort(down.begin(), down.end());
    arc_angles_ = up;
    arc_angles_.insert(arc_angles_.end(), down.begin(), down.end());
  }

  // The tool offset the reorientation aims with: the planner's estimate, or
  // (the paper's iteration) its planar part in {B} from the first arc's
  // Kasa fit, at that arc's orientation.
  Eigen::Vector3d ReorientationTool(const Executor& e) const {
    const Eigen::Vector3d planned = e.model().estimate().tcp_in_flange[e.tool()];
    if (!options_.reorient_from_first_arc) return planned;
    const Session& s = e.session();
    const MotionSummary motions = AnalyzeMotions(s);
    ClosedFormOptions cf;
    cf.circle_fit.method = CircleFitMethod::kKasa;
    const StatusOr<RotationStage> rotation = EstimateSensorRotation(s, motions, cf);
    const ToolMotions* tool = motions.Find(s.tools[e.tool()].name);
    if (!rotation.ok() || !tool) return planned;
    for (size_t i = 0; i < tool->arcs.size(); ++i) {
      const StatusOr<ArcStage> arc =
          EstimateArc(s, *tool, static_cast<int>(i), rotation->base_from_sensor_rotation, cf);
      if (!arc.ok()) continue;
      Eigen::Vector3d in_base = arc->reference_flange_rotation * planned;
      in_base.head<2>() = arc->tcp_in_base_xy;
      return arc->reference_flange_rotation.conjugate() * in_base;
    }
    return planned;
  }

  static Status Fail(const std::string& what, const std::string& why) {
    return Status::Failed("the paper plan found no feasible " + what +
                          " from the current pose: " + why);
  }

  const ProcedureOptions options_;
  Phase phase_ = Phase::kTilt;
  int probes_ = 0;
  Pose arc_center_;
  std::vector<double> done_angles_;
  std::vector<double> arc_angles_;
  size_t arc_next_ = 0;
  bool arc_planned_ = false;
  Pose circle_center_;
  int circle_next_ = 0;
};

// Greedy D-optimal design: among candidate poses (rotations of the start
// orientation about horizontal and vertical axes through the estimated TCP,
// with the TCP moved about inside the sensor), the feasible one that most
// increases log det of the information. While the tool is poorly known only
// small rotations are feasible (their TCP prediction must fit the locate's
// search), so the first moves are small by themselves. Once the data
// determine everything, each pose gets as many locates as the target needs.
class MinimalPlan : public Strategy {
 public:
  explicit MinimalPlan(const ProcedureOptions& options) : options_(options) {}

  StatusOr<std::optional<PoseTarget>> Next(const Executor& e) override {
    if (e.poses() >= options_.max_robot_poses) return std::optional<PoseTarget>();
    if (!e.model().yaw_known()) {
      // First a short horizontal translation: it fixes the sensor's yaw,
      // without which no prediction of a horizontal TCP move is reliable.
      const Pose& now = e.flange();
      std::string why;
      auto target = FirstFeasible(
          e, Shrinking(options_.translation_mm, 0.5),
          [&](double s) {
            return Pose(now.rotation, now.translation + s * Eigen::Vector3d::UnitX());
          },
          "discover", &why);
      if (!target)
        return Status::Failed("the minimal plan found no feasible first translation: " + why);
      return std::optional<PoseTarget>(target);
    }
    const double target = options_.target_margin * options_.target_mm;
    const int n = e.model().num_tangent();
    const double p95_now = e.ToolP95(Eigen::MatrixXd::Zero(n, n));
    if (p95_now <= target) return std::optional<PoseTarget>();
    const CalibrationParameters& x = e.model().estimate();
    const Observation& first = e.first();
    const Eigen::Vector3d start_tcp = *first.tcp_in_sensor;
    const Eigen::MatrixXd posterior = e.model().PosteriorInformation();
    const double base_logdet = LogDet(posterior);

    static const Eigen::Vector3d kAxes[] = {
        Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Eigen::Vector3d(1, 1, 0).normalized(),
        Eigen::Vector3d(1, -1, 0).normalized(), Eigen::Vector3d::UnitZ()};
    static const double kAngles[] = {1, -1, 2, -2, 4, -4, 8, -8, 15, -15, 25, -25, 35, -35};
    static const Eigen::Vector3d kMoves[] = {Eigen::Vector3d::Zero(),    Eigen::Vector3d(15, 0, 0),
                                             Eigen::Vector3d(-15, 0, 0), Eigen::Vector3d(0, 15, 0),
                                             Eigen::Vector3d(0, -15, 0), Eigen::Vector3d(0, 0, 15)};
    std::optional<Pose> best;
    double best_score = -INFINITY;
    for (const Eigen::Vector3d& axis : kAxes)
      for (double angle : kAngles)
        for (const Eigen::Vector3d& move : kMoves) {
          const Eigen::Quaterniond rotation(AxisAngle(axis, angle) *
                                            first.base_from_flange.RotationMatrix());
          const Pose pose = FlangeForTcp(x.base_from_sensor, rotation, x.tcp_in_flange[e.tool()],
                                         start_tcp + move);
          // The tilt limit by the estimate even while the tool's direction
          // is not known to 10 deg (Predict waives it then): with robot noise
          // the information favours large rotations early, and a 300 mm tool
          // leaning 43 deg was turned to 78 deg, past what the locate's scans
          // can touch (the shank crossed a beam).
          if (e.ShankTiltDeg(pose) > options_.max_tilt_deg || !e.Predict(pose).feasible) continue;
          const double score =
              LogDet(posterior + e.model().InformationOf(pose, e.tool())) - base_logdet;
          if (score > best_score) {
            best_score = score;
            best = pose;
          }
        }
    if (!best) return Status::Failed("the minimal plan found no feasible candidate pose");

    // Locates at this pose: one while the data do not yet determine the tool;
    // then the fewest that reach the target now, or a share of the budget.
    int locates = 1;
    const bool determined = std::isfinite(p95_now);
    if (determined) {
      const bool last = e.poses() + 1 >= options_.max_robot_poses;
      locates =
          last ? options_.max_locates_per_pose : std::max(1, options_.max_locates_per_pose / 2);
      for (int k = 1; k <= options_.max_locates_per_pose; ++k)
        if (e.ToolP95(e.model().InformationOf(*best, e.tool(), k)) <= target) {
          locates = k;
          break;
        }
    }
    return std::optional<PoseTarget>(
        PoseTarget{*best, determined ? "precision" : "discover", locates});
  }

 private:
  static double LogDet(const Eigen::MatrixXd& m) {
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(m);
    return ldlt.vectorD().array().max(1e-300).log().sum();
  }

  const ProcedureOptions options_;
};

}  // namespace

ProcedureResult RunProcedure(Cell* cell, const Session& session, const ProcedureOptions& options,
                             ProcedureObserver* observer) {
  CHECK(cell != nullptr);  // A programming error: every caller holds a cell.
  // Refused before any move: options, the tool, a sensor the locate routine
  // cannot use.
  Status refused = options.Check();
  // The cell starts with the first tool mounted, and the plans calibrate it.
  if (refused.ok() && session.tools.empty())
    refused = Status::InvalidInput("the session has no tool to calibrate");
  if (refused.ok() && session.tools.front().offset)
    refused = Status::InvalidInput(
        "the procedure calibrates the mounted tool (the session's first), and its offset is known");
  if (refused.ok() && !cell->HasOwnLocate())
    refused = CheckLocateGeometry(session.sensor, options.locate);
  if (!refused.ok()) {
    ProcedureResult result;
    result.session = session;
    result.status = refused;
    return result;
  }
  Executor executor(cell, session, options, observer);
  std::unique_ptr<Strategy> strategy;
  if (options.plan == PlanKind::kPaper) {
    strategy = std::make_unique<PaperPlan>(options);
  } else {
    strategy = std::make_unique<MinimalPlan>(options);
  }
  Status status = executor.LocateStart();
  while (status.ok()) {
    StatusOr<std::optional<PoseTarget>> next = strategy->Next(executor);
    if (!next.ok()) {
      status = next.status();
      break;
    }
    if (!next->has_value()) break;
    status = executor.Execute(**next);
  }
  // A log longer than the plan: observations the plan would not take.
  if (status.ok() && executor.Replaying())
    status = Status::InvalidInput(
        "the session holds " + std::to_string(session.observations.size()) +
        " observations, more than the plan takes (" +
        std::to_string(executor.session().observations.size()) + "): it is not this plan's log");
  executor.Finish();
  ProcedureResult result = std::move(executor.result());
  result.status = status;
  return result;
}

}  // namespace beamcal
