// CalibrationProblem at its values: the residuals of every block, the
// Jacobian (visited row by row or held), and the information. The building
// and solving of the problem is in calibration_problem.cc.
#include <Eigen/Cholesky>
#include <array>
#include <cmath>
#include <limits>

#include "estimator/calibration_problem.h"
#include "glog/logging.h"

namespace beamcal {

namespace {
BlockVectors SizedFor(const std::vector<CalibrationProblem::Block>& blocks) {
  size_t num_values = 0;
  for (const CalibrationProblem::Block& b : blocks) num_values += b.size;
  BlockVectors out;
  out.Reserve(blocks.size(), num_values);
  return out;
}
}  // namespace

BlockVectors CalibrationProblem::BlockResiduals() const {
  BlockVectors out = SizedFor(blocks_);
  for (size_t i = 0; i < blocks_.size(); ++i) {
    const Block& b = blocks_[i];
    out.Append(b.size, 0.0);
    if (!b.cost->Evaluate(b.parameters.data(), out[i].data(), nullptr))
      out[i].setConstant(std::numeric_limits<double>::quiet_NaN());  // As in BlockErrorsMm.
  }
  return out;
}

BlockVectors CalibrationProblem::BlockErrorsMm() const {
  BlockVectors out = SizedFor(blocks_);
  for (size_t i = 0; i < blocks_.size(); ++i) {
    const Block& b = blocks_[i];
    out.Append(b.size, 0.0);
    Eigen::Map<Eigen::VectorXd> r = out[i];
    // A residual that does not evaluate is NaN, never garbage: a result
    // holding it is refused (Estimate(), exit 4).
    if (!b.measurement->Evaluate(b.parameters.data(), r.data(), nullptr))
      r.setConstant(std::numeric_limits<double>::quiet_NaN());
    if (b.edge < 0 && !b.prior) {
      r = r.cwiseProduct(sigma_tcp_);
    } else if (!b.prior) {
      r *= b.sigma_mm;
    }
  }
  return out;
}

Status CalibrationProblem::VisitJacobian(bool shifts, const JacobianVisitor& visit) const {
  // Each active block evaluated directly, in the layout of
  // ceres::Problem::Evaluate (rows in blocks() order, then the shifts'
  // priors; per row the columns ascending, the rotation's through its
  // manifold's PlusJacobian): a caller that reduces the rows as they come
  // (the information, the observability) never holds the matrix, which at
  // a million measurements was a fifth of the peak memory, twice (Ceres'
  // CompressedRowSparseMatrix and its CRSMatrix copy).
  const int num_tangent_columns = num_tangent();
  std::vector<int> first_column(estimated_blocks_.size());
  for (size_t j = 0, column = 0; j < estimated_blocks_.size(); ++j) {
    first_column[j] = static_cast<int>(column);
    column += tangent_sizes_[j];
  }
  // The shifts' columns follow the tangent ones, in robot_groups() order.
  std::vector<const double*> shift_blocks;
  if (shifts)
    for (const RobotGroup& group : robot_groups_)
      if (group.shift) shift_blocks.push_back(group.shift->u);
  // A parameter block's first column and tangent size; -1 where it is held.
  auto column_of = [&](const double* block, int* tangent_size) {
    for (size_t j = 0; j < estimated_blocks_.size(); ++j)
      if (estimated_blocks_[j] == block) {
        *tangent_size = tangent_sizes_[j];
        return first_column[j];
      }
    *tangent_size = 3;
    for (size_t g = 0; g < shift_blocks.size(); ++g)
      if (shift_blocks[g] == block) return num_tangent_columns + 3 * static_cast<int>(g);
    return -1;
  };
  const Status not_finite = Status::NotConverged(
      "the residuals or their derivatives are not finite at this estimate "
      "(the data overflow the arithmetic)");
  Eigen::Matrix<double, 4, 3, Eigen::RowMajor> plus;
  CHECK(quaternion_manifold_.PlusJacobian(rotation_, plus.data()));
  constexpr int kMaxRows = 16;
  constexpr int kMaxWidth = 4;  // Parameter block sizes: the quaternion's 4 at most.
  constexpr int kMaxColumns = 6 * kMaxWidth;
  std::array<double, kMaxRows> residuals;
  std::array<std::array<double, kMaxRows * kMaxWidth>, 6> storage;
  std::array<int, kMaxColumns> cols;
  std::array<double, kMaxRows * kMaxColumns> values;
  // As Ceres' evaluation, a cost that overflows fails too (a residual of
  // 1e302 sigmas is finite, its square is not).
  double total_cost = 0.0;
  auto evaluate = [&](const Block* b, const ceres::CostFunction& cost,
                      const double* const* parameters, int num_parameters, int size) {
    CHECK_LE(size, kMaxRows);
    CHECK_LE(num_parameters, 6);
    // The evaluated parameters in column order: (first column, block, tangent size).
    std::array<std::array<int, 3>, 6> order{};
    int num_order = 0;
    std::array<double*, 6> jacobians{};
    for (int j = 0; j < num_parameters; ++j) {
      int tangent = 0;
      const int column = column_of(parameters[j], &tangent);
      if (column < 0) continue;
      CHECK_LE(cost.parameter_block_sizes()[j], kMaxWidth);
      jacobians[j] = storage[j].data();
      order[num_order++] = {column, j, tangent};
    }
    for (int o = 1; o < num_order; ++o)  // Insertion sort of at most 6.
      for (int q = o; q > 0 && order[q][0] < order[q - 1][0]; --q)
        std::swap(order[q], order[q - 1]);
    if (!cost.Evaluate(parameters, residuals.data(), jacobians.data())) return false;
    for (int r = 0; r < size; ++r) total_cost += 0.5 * residuals[r] * residuals[r];
    int width = 0;
    for (int o = 0; o < num_order; ++o)
      for (int c = 0; c < order[o][2]; ++c) cols[width++] = order[o][0] + c;
    for (int r = 0; r < size; ++r) {
      if (!std::isfinite(residuals[r])) return false;
      double* out = values.data() + r * width;
      for (int o = 0; o < num_order; ++o) {
        const int j = order[o][1], tangent = order[o][2];
        const int global = cost.parameter_block_sizes()[j];
        const double* row = jacobians[j] + r * global;
        for (int c = 0; c < tangent; ++c) {
          double value = row[c];
          // The quaternion's 4 columns to its 3 tangent ones, summed in the
          // order of Ceres' ResidualBlock.
          if (global != tangent) {
            value = 0.0;
            for (int k = 0; k < global; ++k) value += row[k] * plus(k, c);
          }
          if (!std::isfinite(value)) return false;
          *out++ = value;
        }
      }
    }
    visit(b, size, width, cols.data(), values.data());
    return true;
  };
  for (const Block& b : blocks_)
    if (b.active && !evaluate(&b, *b.cost, b.parameters.data(), b.num_parameters, b.size))
      return not_finite;
  for (const RobotGroup& group : robot_groups_) {
    if (!shifts || !group.shift) continue;
    double* u[] = {group.shift->u};
    if (!evaluate(nullptr, group.shift->prior, u, 1, 3)) return not_finite;
  }
  if (!std::isfinite(total_cost)) return not_finite;
  return Status::Ok();
}

StatusOr<ceres::CRSMatrix> CalibrationProblem::EvaluateJacobian(bool shifts) {
  ceres::CRSMatrix jacobian;
  jacobian.num_cols = num_tangent();
  for (const RobotGroup& group : robot_groups_)
    if (shifts && group.shift) jacobian.num_cols += 3;
  jacobian.num_rows = 0;
  jacobian.rows.push_back(0);
  const Status visited = VisitJacobian(shifts, [&](const Block*, int size, int width,
                                                   const int* cols, const double* values) {
    for (int r = 0; r < size; ++r) {
      jacobian.cols.insert(jacobian.cols.end(), cols, cols + width);
      jacobian.values.insert(jacobian.values.end(), values + r * width, values + (r + 1) * width);
      jacobian.rows.push_back(static_cast<int>(jacobian.values.size()));
    }
    jacobian.num_rows += size;
  });
  if (!visited.ok()) return visited;
  return jacobian;
}

namespace {
Eigen::MatrixXd Dense(const ceres::CRSMatrix& jacobian) {
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(jacobian.num_rows, jacobian.num_cols);
  for (int row = 0; row < jacobian.num_rows; ++row)
    for (int a = jacobian.rows[row]; a < jacobian.rows[row + 1]; ++a)
      dense(row, jacobian.cols[a]) = jacobian.values[a];
  return dense;
}
}  // namespace

StatusOr<Eigen::MatrixXd> CalibrationProblem::Jacobian() {
  // The robot shifts held where they are: the geometry of the measurements.
  StatusOr<ceres::CRSMatrix> jacobian = EvaluateJacobian(false);
  if (!jacobian.ok()) return jacobian.status();
  return Dense(*jacobian);
}

StatusOr<Eigen::MatrixXd> CalibrationProblem::Information(int* num_residuals) {
  if (has_robot_shifts()) {
    StatusOr<ceres::CRSMatrix> jacobian = EvaluateJacobian(true);
    if (!jacobian.ok()) return jacobian.status();
    // A shift's prior adds 3 rows and its u 3 unknowns: the measurements'
    // degrees of freedom are the rows without the priors'.
    const int num_shift_columns = jacobian->num_cols - num_tangent();
    if (num_residuals) *num_residuals = jacobian->num_rows - num_shift_columns;
    Eigen::MatrixXd information = InformationFromJacobian(*jacobian, num_tangent());
    if (!information.allFinite()) return InformationSum::NotFinite();
    return information;
  }
  // Row by row as it is evaluated, without the matrix.
  InformationSum sum(num_tangent());
  const Status visited =
      VisitJacobian(false, [&](const Block*, int size, int width, const int* cols,
                               const double* values) { sum.Add(size, width, cols, values); });
  if (!visited.ok()) return visited;
  if (num_residuals) *num_residuals = sum.num_rows();
  return sum.Take();
}

void InformationSum::Add(int size, int width, const int* cols, const double* values) {
  // The same sums in the same order as InformationFromJacobian's.
  const Eigen::Index n = information_.rows();
  for (int r = 0; r < size; ++r) {
    const double* row = values + r * width;
    for (int a = 0; a < width; ++a) {
      double* column = information_.data() + static_cast<Eigen::Index>(cols[a]);
      for (int b = 0; b < width; ++b)
        column[static_cast<Eigen::Index>(cols[b]) * n] += row[a] * row[b];
    }
  }
  num_rows_ += size;
}

StatusOr<Eigen::MatrixXd> InformationSum::Take() {
  if (!information_.allFinite()) return NotFinite();
  return std::move(information_);
}

Status InformationSum::NotFinite() {
  return Status::NotConverged(
      "the information matrix is not finite at this estimate "
      "(the data overflow the arithmetic)");
}

Eigen::MatrixXd InformationFromJacobian(const ceres::CRSMatrix& jacobian, int nuisance_begin) {
  const int n = nuisance_begin < 0 ? jacobian.num_cols : nuisance_begin;
  const int num_nuisance = (jacobian.num_cols - n) / 3;
  Eigen::MatrixXd info = Eigen::MatrixXd::Zero(n, n);
  if (num_nuisance == 0) {
    // The same sums in the same order, without the nuisance branches.
    for (int row = 0; row < jacobian.num_rows; ++row) {
      const int begin = jacobian.rows[row], end = jacobian.rows[row + 1];
      for (int a = begin; a < end; ++a) {
        const double value = jacobian.values[a];
        double* column = info.data() + static_cast<Eigen::Index>(jacobian.cols[a]);
        for (int b = begin; b < end; ++b)
          column[static_cast<Eigen::Index>(jacobian.cols[b]) * n] += value * jacobian.values[b];
      }
    }
    return info;
  }
  // Per nuisance block: its 3 x 3 information and its coupling with the rest.
  std::vector<Eigen::Matrix3d> own(num_nuisance, Eigen::Matrix3d::Zero());
  std::vector<Eigen::MatrixXd> coupling(num_nuisance);
  for (int row = 0; row < jacobian.num_rows; ++row) {
    const int begin = jacobian.rows[row], end = jacobian.rows[row + 1];
    for (int a = begin; a < end; ++a) {
      const int ca = jacobian.cols[a];
      for (int b = begin; b < end; ++b) {
        const int cb = jacobian.cols[b];
        const double v = jacobian.values[a] * jacobian.values[b];
        if (ca < n && cb < n) {
          info(ca, cb) += v;
        } else if (ca >= n && cb >= n) {
          own[(ca - n) / 3]((ca - n) % 3, (cb - n) % 3) += v;
        } else if (ca >= n) {
          Eigen::MatrixXd& c = coupling[(ca - n) / 3];
          if (c.size() == 0) c = Eigen::MatrixXd::Zero(3, n);
          c((ca - n) % 3, cb) += v;
        }
      }
    }
  }
  // Schur complement: I_xx - I_xu I_uu^-1 I_ux (I_uu holds the prior's
  // identity: positive definite).
  for (int g = 0; g < num_nuisance; ++g)
    if (coupling[g].size() > 0) info -= coupling[g].transpose() * own[g].llt().solve(coupling[g]);
  return info;
}

}  // namespace beamcal
