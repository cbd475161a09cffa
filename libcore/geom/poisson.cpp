#include "geom/poisson.h"

#include <numeric>
#include <string>

#include "base/error.h"

namespace gh::geom {
namespace {

int FindRoot(std::vector<int>& parent, int v) {
  while (parent[v] != v) {
    parent[v] = parent[parent[v]];
    v = parent[v];
  }
  return v;
}

void RequireCpu(const torch::Tensor& tensor, const char* name) {
  if (!tensor.device().is_cpu()) {
    throw Error(std::string("PoissonSolver: '") + name + "' is on " + tensor.device().str() +
                "; the sparse solve runs on the CPU: move it with .cpu() first");
  }
}

// Differentiable solve; the solver pointer travels as an integer in the context (it must outlive
// the graph, which it does in every caller: the solver owns the template).
class PoissonFunction : public torch::autograd::Function<PoissonFunction> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, torch::Tensor jacobians,
                               torch::Tensor translation, int64_t solver_address) {
    const auto* solver = reinterpret_cast<const PoissonSolver*>(solver_address);
    ctx->saved_data["solver"] = solver_address;
    const int64_t batch = jacobians.size(0);
    const int num_faces = solver->NumFaces();
    const int num_vertices = solver->NumVertices();
    torch::Tensor j64 = jacobians.to(torch::kFloat64).contiguous();
    auto j = j64.accessor<double, 4>();
    Eigen::MatrixXd p(3 * num_faces, 3 * batch);
    for (int64_t b = 0; b < batch; ++b) {
      for (int f = 0; f < num_faces; ++f) {
        for (int c = 0; c < 3; ++c) {
          for (int k = 0; k < 3; ++k) p(3 * f + k, 3 * b + c) = j[b][f][c][k];
        }
      }
    }
    const Eigen::MatrixXd x = solver->SolveCentred(p);
    torch::Tensor out = torch::empty({batch, num_vertices, 3}, torch::kFloat64);
    auto o = out.accessor<double, 3>();
    torch::Tensor t64 = translation.to(torch::kFloat64).contiguous();
    auto t = t64.accessor<double, 2>();
    for (int64_t b = 0; b < batch; ++b) {
      for (int v = 0; v < num_vertices; ++v) {
        for (int c = 0; c < 3; ++c) o[b][v][c] = x(v, 3 * b + c) + t[b][c];
      }
    }
    return out.to(jacobians.scalar_type());
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad_outputs) {
    const auto* solver = reinterpret_cast<const PoissonSolver*>(ctx->saved_data["solver"].toInt());
    const torch::Tensor grad = grad_outputs[0];
    const int64_t batch = grad.size(0);
    const int num_faces = solver->NumFaces();
    const int num_vertices = solver->NumVertices();
    torch::Tensor g64 = grad.to(torch::kFloat64).contiguous();
    auto g = g64.accessor<double, 3>();
    Eigen::MatrixXd grad_x(num_vertices, 3 * batch);
    for (int64_t b = 0; b < batch; ++b) {
      for (int v = 0; v < num_vertices; ++v) {
        for (int c = 0; c < 3; ++c) grad_x(v, 3 * b + c) = g[b][v][c];
      }
    }
    const Eigen::MatrixXd grad_p = solver->SolveCentredAdjoint(grad_x);
    torch::Tensor grad_j = torch::empty({batch, num_faces, 3, 3}, torch::kFloat64);
    auto gj = grad_j.accessor<double, 4>();
    for (int64_t b = 0; b < batch; ++b) {
      for (int f = 0; f < num_faces; ++f) {
        for (int c = 0; c < 3; ++c) {
          for (int k = 0; k < 3; ++k) gj[b][f][c][k] = grad_p(3 * f + k, 3 * b + c);
        }
      }
    }
    torch::Tensor grad_t = g64.sum(1);
    return {grad_j.to(grad.scalar_type()), grad_t.to(grad.scalar_type()), torch::Tensor()};
  }
};

}  // namespace

PoissonSolver::PoissonSolver(const TriMesh& tmpl)
    : num_vertices_(tmpl.NumVertices()), num_faces_(tmpl.NumFaces()) {
  if (num_vertices_ < 3 || num_faces_ < 1) throw Error("PoissonSolver: empty template");
  const Eigen::MatrixX3d& v = tmpl.vertices;
  std::vector<Eigen::Triplet<double>> triplets;
  triplets.reserve(9 * num_faces_);
  face_area_.resize(num_faces_);
  std::vector<int> parent(num_vertices_);
  std::iota(parent.begin(), parent.end(), 0);
  for (int f = 0; f < num_faces_; ++f) {
    int idx[3];
    for (int k = 0; k < 3; ++k) {
      idx[k] = tmpl.faces(f, k);
      if (idx[k] < 0 || idx[k] >= num_vertices_) {
        throw Error("PoissonSolver: face " + std::to_string(f) +
                    " has a vertex index out of range");
      }
    }
    const Eigen::Vector3d p0 = v.row(idx[0]), p1 = v.row(idx[1]), p2 = v.row(idx[2]);
    const Eigen::Vector3d normal = (p1 - p0).cross(p2 - p0);
    const double twice_area = normal.norm();
    if (!(twice_area > 1e-14)) {
      throw Error("PoissonSolver: template face " + std::to_string(f) +
                  " is degenerate (zero area); the gradient operator needs proper triangles");
    }
    face_area_[f] = 0.5 * twice_area;
    const Eigen::Vector3d unit_normal = normal / twice_area;
    // Gradient of the hat function of corner i: n x (opposite edge) / (2 area).
    const Eigen::Vector3d edges[3] = {p2 - p1, p0 - p2, p1 - p0};
    for (int i = 0; i < 3; ++i) {
      const Eigen::Vector3d grad = unit_normal.cross(edges[i]) / twice_area;
      for (int k = 0; k < 3; ++k) triplets.emplace_back(3 * f + k, idx[i], grad[k]);
    }
    const int r0 = FindRoot(parent, idx[0]);
    for (int i = 1; i < 3; ++i) parent[FindRoot(parent, idx[i])] = r0;
  }
  gradient_.resize(3 * num_faces_, num_vertices_);
  gradient_.setFromTriplets(triplets.begin(), triplets.end());

  // Components; the first vertex of each is pinned.
  centroid_ = v.colwise().mean().transpose();
  component_of_vertex_.assign(num_vertices_, -1);
  std::vector<int> component_of_root(num_vertices_, -1);
  free_index_.assign(num_vertices_, -1);
  std::vector<Eigen::Vector3d> component_sum;
  int num_free = 0;
  for (int i = 0; i < num_vertices_; ++i) {
    const int root = FindRoot(parent, i);
    if (component_of_root[root] < 0) {
      component_of_root[root] = static_cast<int>(component_size_.size());
      component_size_.push_back(0);
      component_sum.push_back(Eigen::Vector3d::Zero());
    } else {
      free_index_[i] = num_free++;
    }
    const int c = component_of_root[root];
    component_of_vertex_[i] = c;
    component_size_[c] += 1;
    component_sum[c] += v.row(i).transpose();
  }
  component_offset_.resize(component_size_.size());
  for (size_t c = 0; c < component_size_.size(); ++c) {
    component_offset_[c] = component_sum[c] / component_size_[c] - centroid_;
  }

  // Reduced Laplacian over the free vertices.
  Eigen::SparseMatrix<double> mass_gradient = gradient_;
  for (int f = 0; f < num_faces_; ++f) {
    for (int k = 0; k < 3; ++k) mass_gradient.row(3 * f + k) *= face_area_[f];
  }
  const Eigen::SparseMatrix<double> laplacian = gradient_.transpose() * mass_gradient;
  std::vector<Eigen::Triplet<double>> reduced_triplets;
  reduced_triplets.reserve(laplacian.nonZeros());
  for (int col = 0; col < laplacian.outerSize(); ++col) {
    for (Eigen::SparseMatrix<double>::InnerIterator it(laplacian, col); it; ++it) {
      const int r = free_index_[it.row()], c = free_index_[it.col()];
      if (r >= 0 && c >= 0) reduced_triplets.emplace_back(r, c, it.value());
    }
  }
  Eigen::SparseMatrix<double> reduced(num_free, num_free);
  reduced.setFromTriplets(reduced_triplets.begin(), reduced_triplets.end());
  factor_ = std::make_shared<Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>>();
  if (num_free > 0) {
    factor_->compute(reduced);
    if (factor_->info() != Eigen::Success) {
      throw Error("PoissonSolver: the Laplacian factorisation failed (is the template manifold?)");
    }
  }
}

Eigen::MatrixXd PoissonSolver::SolvePinned(const Eigen::MatrixXd& rhs) const {
  const int num_free = num_vertices_ - NumComponents();
  Eigen::MatrixXd reduced(num_free, rhs.cols());
  for (int i = 0; i < num_vertices_; ++i) {
    if (free_index_[i] >= 0) reduced.row(free_index_[i]) = rhs.row(i);
  }
  Eigen::MatrixXd solved = num_free > 0 ? Eigen::MatrixXd(factor_->solve(reduced)) : reduced;
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(num_vertices_, rhs.cols());
  for (int i = 0; i < num_vertices_; ++i) {
    if (free_index_[i] >= 0) x.row(i) = solved.row(free_index_[i]);
  }
  return x;
}

Eigen::MatrixXd PoissonSolver::SolveCentred(const Eigen::MatrixXd& p) const {
  if (p.rows() != 3 * num_faces_ || p.cols() % 3 != 0) {
    throw Error("PoissonSolver: right-hand side has the wrong shape");
  }
  Eigen::MatrixXd weighted = p;
  for (int f = 0; f < num_faces_; ++f) weighted.middleRows(3 * f, 3) *= face_area_[f];
  const Eigen::MatrixXd rhs = gradient_.transpose() * weighted;  // V x 3B
  Eigen::MatrixXd x = SolvePinned(rhs);
  // Place each component: its mean at the template component's offset from the centroid.
  Eigen::MatrixXd mean = Eigen::MatrixXd::Zero(NumComponents(), x.cols());
  for (int i = 0; i < num_vertices_; ++i) mean.row(component_of_vertex_[i]) += x.row(i);
  for (int c = 0; c < NumComponents(); ++c) {
    mean.row(c) /= component_size_[c];
    for (Eigen::Index col = 0; col < x.cols(); ++col) mean(c, col) -= component_offset_[c][col % 3];
  }
  for (int i = 0; i < num_vertices_; ++i) x.row(i) -= mean.row(component_of_vertex_[i]);
  return x;
}

Eigen::MatrixXd PoissonSolver::SolveCentredAdjoint(const Eigen::MatrixXd& grad_vertices) const {
  if (grad_vertices.rows() != num_vertices_) {
    throw Error("PoissonSolver: vertex gradient has the wrong shape");
  }
  // Adjoint of the per-component centring (symmetric), then of the pinned solve, then of G^T M.
  Eigen::MatrixXd g = grad_vertices;
  Eigen::MatrixXd mean = Eigen::MatrixXd::Zero(NumComponents(), g.cols());
  for (int i = 0; i < num_vertices_; ++i) mean.row(component_of_vertex_[i]) += g.row(i);
  for (int c = 0; c < NumComponents(); ++c) mean.row(c) /= component_size_[c];
  for (int i = 0; i < num_vertices_; ++i) g.row(i) -= mean.row(component_of_vertex_[i]);
  const Eigen::MatrixXd y = SolvePinned(g);
  Eigen::MatrixXd grad_p = gradient_ * y;
  for (int f = 0; f < num_faces_; ++f) grad_p.middleRows(3 * f, 3) *= face_area_[f];
  return grad_p;
}

torch::Tensor PoissonSolver::JacobiansOf(const Eigen::MatrixX3d& deformed) const {
  if (deformed.rows() != num_vertices_) {
    throw Error("PoissonSolver::JacobiansOf: vertex count differs from the template");
  }
  const Eigen::MatrixXd grads = gradient_ * deformed;  // 3F x 3
  torch::Tensor out = torch::empty({num_faces_, 3, 3}, torch::kFloat64);
  auto o = out.accessor<double, 3>();
  for (int f = 0; f < num_faces_; ++f) {
    for (int c = 0; c < 3; ++c) {
      for (int k = 0; k < 3; ++k) o[f][c][k] = grads(3 * f + k, c);
    }
  }
  return out;
}

torch::Tensor PoissonSolver::Solve(const torch::Tensor& jacobians,
                                   const torch::Tensor& translation) const {
  RequireCpu(jacobians, "jacobians");
  RequireCpu(translation, "translation");
  if (jacobians.dim() != 4 || jacobians.size(1) != num_faces_ || jacobians.size(2) != 3 ||
      jacobians.size(3) != 3) {
    throw Error("PoissonSolver::Solve: jacobians must be [B," + std::to_string(num_faces_) +
                ",3,3], got " + std::to_string(jacobians.dim()) + "-d " +
                std::string(c10::str(jacobians.sizes())));
  }
  if (translation.dim() != 2 || translation.size(0) != jacobians.size(0) ||
      translation.size(1) != 3) {
    throw Error("PoissonSolver::Solve: translation must be [B,3] with the jacobians' B");
  }
  return PoissonFunction::apply(jacobians, translation, reinterpret_cast<int64_t>(this));
}

}  // namespace gh::geom
