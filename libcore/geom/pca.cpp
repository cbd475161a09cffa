#include "geom/pca.h"

#include <Eigen/Eigenvalues>
#include <cmath>

#include "base/error.h"
#include "base/fileio.h"
#include "base/npy.h"
#include "io/formats.h"
namespace gh::geom {
namespace {

std::vector<double> ReadNpyShaped(const fs::path& path, const std::vector<int64_t>& shape) {
  const NpyArray array = ReadNpy(path.string());
  if (array.shape != shape) {
    std::string want, got;
    for (int64_t s : shape) want += std::to_string(s) + " ";
    for (int64_t s : array.shape) got += std::to_string(s) + " ";
    throw InputError(path.string(), "shape [" + got + "] where [" + want + "] was expected");
  }
  std::vector<double> values = array.AsDouble();
  for (double v : values) {
    if (!std::isfinite(v)) throw InputError(path.string(), "contains NaN or infinite values");
  }
  return values;
}

}  // namespace

std::string GeometryTopologyHash(const TriMesh& mesh) {
  TriMesh bare;
  bare.vertices = mesh.vertices;
  bare.faces = mesh.faces;
  return TopologyHash(bare);
}

TriMesh HairPca::MeshAt(const Eigen::VectorXd& theta) const {
  if (theta.size() > NumComponents()) throw Error("HairPca::MeshAt: too many coefficients");
  Eigen::VectorXd flat = mean;
  if (theta.size() > 0) flat += sigma * components.leftCols(theta.size()) * theta;
  TriMesh mesh;
  mesh.vertices = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(
      flat.data(), NumVertices(), 3);
  mesh.faces = faces;
  mesh.uvs = uvs;
  mesh.face_uvs = face_uvs;
  return mesh;
}

Eigen::VectorXd HairPca::Project(const Eigen::MatrixX3d& vertices) const {
  if (vertices.rows() != NumVertices()) throw Error("HairPca::Project: vertex count differs");
  Eigen::VectorXd flat(3 * vertices.rows());
  for (Eigen::Index v = 0; v < vertices.rows(); ++v) flat.segment<3>(3 * v) = vertices.row(v);
  return components.transpose() * (flat - mean) / sigma;
}

HairPca ComputeHairPca(const TriMesh& tmpl, const std::vector<TriMesh>& fits,
                       const std::vector<std::string>& subjects, int num_components) {
  if (fits.size() < 2) {
    throw InputError(
        subjects.empty() ? std::string("fits") : subjects[0],
        "the PCA needs at least two fitted meshes, got " + std::to_string(fits.size()));
  }
  if (subjects.size() != fits.size()) throw Error("ComputeHairPca: one subject name per fit");
  if (num_components < 1) throw OptionError("components", "must be at least 1");
  const std::string hash = GeometryTopologyHash(tmpl);
  const int n = static_cast<int>(fits.size());
  const int dims = 3 * tmpl.NumVertices();
  Eigen::MatrixXd data(n, dims);
  for (int i = 0; i < n; ++i) {
    const TriMesh& fit = fits[i];
    if (fit.NumVertices() != tmpl.NumVertices() || fit.NumFaces() != tmpl.NumFaces() ||
        fit.faces != tmpl.faces) {
      throw InputError(subjects[i],
                       "topology differs from the template (" + std::to_string(fit.NumVertices()) +
                           " vertices, " + std::to_string(fit.NumFaces()) + " faces; template " +
                           std::to_string(tmpl.NumVertices()) + " / " +
                           std::to_string(tmpl.NumFaces()) + ", same face order needed)");
    }
    if (!fit.vertices.allFinite()) throw InputError(subjects[i], "has NaN or infinite vertices");
    for (int v = 0; v < tmpl.NumVertices(); ++v) data.block<1, 3>(i, 3 * v) = fit.vertices.row(v);
  }
  HairPca pca;
  pca.mean = data.colwise().mean().transpose();
  Eigen::MatrixXd centred = data.rowwise() - pca.mean.transpose();
  pca.sigma = std::sqrt(centred.squaredNorm() / static_cast<double>(centred.size()));
  if (!(pca.sigma > 0.0)) throw InputError(subjects[0], "all fits are identical: no variation");
  const Eigen::MatrixXd z = centred / pca.sigma;
  // Thin SVD through the N x N Gram matrix: Z Z^T = U S^2 U^T, X = Z^T U S^-1.
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(z * z.transpose());
  const Eigen::VectorXd ev = eigen.eigenvalues().reverse();  // descending
  const Eigen::MatrixXd u = eigen.eigenvectors().rowwise().reverse();
  const double total = ev.cwiseMax(0.0).sum();
  int rank = 0;
  while (rank < n - 1 && ev[rank] > 1e-10 * ev[0]) ++rank;
  pca.num_valid_components = std::min(num_components, rank);
  pca.components = Eigen::MatrixXd::Zero(dims, num_components);
  pca.variances = Eigen::VectorXd::Zero(num_components);
  pca.explained_variance_ratio = Eigen::VectorXd::Zero(num_components);
  for (int k = 0; k < pca.num_valid_components; ++k) {
    const double s = std::sqrt(ev[k]);
    pca.components.col(k) = z.transpose() * u.col(k) / s;
    pca.variances[k] = ev[k] / (n - 1);
    pca.explained_variance_ratio[k] = ev[k] / total;
  }
  pca.faces = tmpl.faces;
  pca.uvs = tmpl.uvs;
  pca.face_uvs = tmpl.face_uvs;
  pca.topology_hash = hash;
  pca.subjects = subjects;
  return pca;
}

void WriteHairPca(const std::string& dir, const HairPca& pca) {
  const fs::path root(dir);
  fs::create_directories(root);
  // The manifest goes first and comes back last, with the digest of every array: a run killed
  // in between leaves no pca.json, and arrays of another run never pass as this one's.
  std::error_code ec;
  fs::remove(root / "pca.json", ec);
  const int v = pca.NumVertices();
  const int k = pca.NumComponents();
  std::vector<double> mean(pca.mean.data(), pca.mean.data() + pca.mean.size());
  WriteNpy((root / "mean.npy").string(), MakeNpy(mean, {v, 3}));
  std::vector<double> comps(static_cast<size_t>(k) * 3 * v);
  for (int c = 0; c < k; ++c) {
    for (int i = 0; i < 3 * v; ++i)
      comps[static_cast<size_t>(c) * 3 * v + i] = pca.components(i, c);
  }
  WriteNpy((root / "components.npy").string(), MakeNpy(comps, {k, v, 3}));
  WriteNpy((root / "variances.npy").string(),
           MakeNpy(std::vector<double>(pca.variances.data(), pca.variances.data() + k), {k}));
  WriteNpy((root / "explained_variance_ratio.npy").string(),
           MakeNpy(std::vector<double>(pca.explained_variance_ratio.data(),
                                       pca.explained_variance_ratio.data() + k),
                   {k}));
  auto write_ints = [&](const std::string& name, const Eigen::MatrixXi& m) {
    std::vector<int32_t> values(m.size());
    for (Eigen::Index r = 0; r < m.rows(); ++r) {
      for (Eigen::Index c = 0; c < m.cols(); ++c) values[r * m.cols() + c] = m(r, c);
    }
    WriteNpy((root / name).string(), MakeNpy(values, {m.rows(), m.cols()}));
  };
  write_ints("faces.npy", pca.faces);
  Json files = {{"mean", "mean.npy"},
                {"components", "components.npy"},
                {"variances", "variances.npy"},
                {"explained_variance_ratio", "explained_variance_ratio.npy"},
                {"faces", "faces.npy"}};
  if (pca.uvs.rows() > 0) {
    std::vector<double> uvs(static_cast<size_t>(pca.uvs.rows()) * 2);
    for (Eigen::Index r = 0; r < pca.uvs.rows(); ++r) {
      uvs[2 * r] = pca.uvs(r, 0);
      uvs[2 * r + 1] = pca.uvs(r, 1);
    }
    WriteNpy((root / "uvs.npy").string(), MakeNpy(uvs, {pca.uvs.rows(), 2}));
    write_ints("face_uvs.npy", pca.face_uvs);
    files["uvs"] = "uvs.npy";
    files["face_uvs"] = "face_uvs.npy";
  }
  Json manifest = io::MakeManifest(io::kHairPcaFormat);
  manifest["num_vertices"] = v;
  manifest["num_faces"] = pca.faces.rows();
  manifest["num_components"] = k;
  manifest["num_valid_components"] = pca.num_valid_components;
  manifest["padding"] = k > pca.num_valid_components
                            ? "components " + std::to_string(pca.num_valid_components) + ".." +
                                  std::to_string(k - 1) +
                                  " are zero vectors with zero variance (too few fits)"
                            : "none";
  manifest["sigma"] = pca.sigma;
  manifest["sigma_unit"] = "world units";
  manifest["model"] = "vertices = mean + sigma * sum_k theta_k components[k]";
  manifest["topology_hash"] = pca.topology_hash;
  manifest["subjects"] = pca.subjects;
  manifest["num_subjects"] = pca.subjects.size();
  manifest["variances"] = std::vector<double>(pca.variances.data(), pca.variances.data() + k);
  manifest["explained_variance_ratio"] = std::vector<double>(
      pca.explained_variance_ratio.data(), pca.explained_variance_ratio.data() + k);
  manifest["files"] = files;
  Json digests = Json::object();
  for (const auto& [key, name] : files.items()) {
    digests[name.get<std::string>()] = FileDigest(root / name.get<std::string>());
  }
  manifest["file_digests"] = digests;
  WriteJsonAtomic(root / "pca.json", manifest);
}

HairPca ReadHairPca(const std::string& dir) {
  const fs::path root(dir);
  const fs::path manifest_path = root / "pca.json";
  const Json manifest = io::ReadManifest(manifest_path, io::kHairPcaFormat);
  HairPca pca;
  const int v = JsonGet<int>(manifest, "num_vertices", manifest_path);
  const int f = JsonGet<int>(manifest, "num_faces", manifest_path);
  const int k = JsonGet<int>(manifest, "num_components", manifest_path);
  pca.num_valid_components = JsonGet<int>(manifest, "num_valid_components", manifest_path);
  pca.sigma = JsonGet<double>(manifest, "sigma", manifest_path);
  pca.topology_hash = JsonGet<std::string>(manifest, "topology_hash", manifest_path);
  pca.subjects = JsonGet<std::vector<std::string>>(manifest, "subjects", manifest_path);
  if (v < 3 || f < 1 || k < 1 || pca.num_valid_components < 0 || pca.num_valid_components > k ||
      !(pca.sigma > 0.0) || !std::isfinite(pca.sigma)) {
    throw InputError(manifest_path.string(), "inconsistent sizes or sigma");
  }
  const Json files = JsonGet<Json>(manifest, "files", manifest_path);
  const Json digests = manifest.value("file_digests", Json::object());
  auto file = [&](const std::string& key) {
    const std::string name = JsonGet<std::string>(files, key, manifest_path);
    if (name.empty() || name.find('/') != std::string::npos || name == "..")
      throw InputError(manifest_path.string(), "file name '" + name + "' is not in the folder");
    const fs::path path = root / name;
    const std::string want = digests.is_object() ? digests.value(name, std::string()) : "";
    if (!want.empty() && FileDigest(path) != want) {
      throw InputError(path.string(),
                       "does not match pca.json (written by another or an "
                       "interrupted build-pca run); rerun build-pca");
    }
    return path;
  };
  const std::vector<double> mean = ReadNpyShaped(file("mean"), {v, 3});
  pca.mean = Eigen::Map<const Eigen::VectorXd>(mean.data(), 3 * v);
  const std::vector<double> comps = ReadNpyShaped(file("components"), {k, v, 3});
  pca.components.resize(3 * v, k);
  for (int c = 0; c < k; ++c) {
    for (int i = 0; i < 3 * v; ++i)
      pca.components(i, c) = comps[static_cast<size_t>(c) * 3 * v + i];
  }
  const std::vector<double> var = ReadNpyShaped(file("variances"), {k});
  pca.variances = Eigen::Map<const Eigen::VectorXd>(var.data(), k);
  const std::vector<double> ratio = ReadNpyShaped(file("explained_variance_ratio"), {k});
  pca.explained_variance_ratio = Eigen::Map<const Eigen::VectorXd>(ratio.data(), k);
  auto read_ints = [&](const fs::path& path, int64_t rows, int64_t cols, int64_t limit) {
    const std::vector<double> values = ReadNpyShaped(path, {rows, cols});
    Eigen::MatrixX3i m(rows, 3);
    for (int64_t r = 0; r < rows; ++r) {
      for (int c = 0; c < 3; ++c) {
        const double value = values[r * cols + c];
        if (value < 0 || value >= limit) throw InputError(path.string(), "index out of range");
        m(r, c) = static_cast<int>(value);
      }
    }
    return m;
  };
  pca.faces = read_ints(file("faces"), f, 3, v);
  if (files.contains("uvs")) {
    const NpyArray uv_array = ReadNpy(file("uvs").string());
    if (uv_array.shape.size() != 2 || uv_array.shape[1] != 2) {
      throw InputError(file("uvs").string(), "expected [T,2]");
    }
    const std::vector<double> uvs = uv_array.AsDouble();
    pca.uvs.resize(uv_array.shape[0], 2);
    for (int64_t r = 0; r < uv_array.shape[0]; ++r) pca.uvs.row(r) << uvs[2 * r], uvs[2 * r + 1];
    pca.face_uvs = read_ints(file("face_uvs"), f, 3, uv_array.shape[0]);
  }
  const TriMesh mean_mesh = pca.MeshAt(Eigen::VectorXd());
  if (GeometryTopologyHash(mean_mesh) != pca.topology_hash) {
    throw InputError(manifest_path.string(), "topology_hash does not match faces.npy");
  }
  return pca;
}

HairPcaModel::HairPcaModel(const HairPca& pca, torch::Device device)
    : num_valid_(pca.num_valid_components) {
  const int dims = static_cast<int>(pca.mean.size());
  const int k = pca.NumComponents();
  mean_ = torch::empty({dims}, torch::kFloat64);
  basis_ = torch::empty({k, dims}, torch::kFloat64);
  variances_ = torch::empty({k}, torch::kFloat64);
  for (int i = 0; i < dims; ++i) mean_[i] = pca.mean[i];
  auto b = basis_.accessor<double, 2>();
  for (int c = 0; c < k; ++c) {
    for (int i = 0; i < dims; ++i) b[c][i] = pca.sigma * pca.components(i, c);
    variances_[c] = pca.variances[c];
  }
  faces_ = torch::empty({pca.faces.rows(), 3}, torch::kInt64);
  auto fa = faces_.accessor<int64_t, 2>();
  for (Eigen::Index f = 0; f < pca.faces.rows(); ++f) {
    for (int c = 0; c < 3; ++c) fa[f][c] = pca.faces(f, c);
  }
  mean_ = mean_.to(device, torch::kFloat32);
  basis_ = basis_.to(device, torch::kFloat32);
  variances_ = variances_.to(device, torch::kFloat32);
  faces_ = faces_.to(device);
}

torch::Tensor HairPcaModel::Vertices(const torch::Tensor& theta) const {
  if (theta.dim() != 2 || theta.size(1) > NumComponents()) {
    throw Error("HairPcaModel::Vertices: theta must be [B,k] with k <= " +
                std::to_string(NumComponents()));
  }
  const int64_t k = theta.size(1);
  torch::Tensor flat =
      mean_.unsqueeze(0) + torch::matmul(theta.to(mean_.dtype()), basis_.slice(0, 0, k));
  return flat.view({theta.size(0), -1, 3});
}

}  // namespace gh::geom
