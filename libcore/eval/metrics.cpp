#include "eval/metrics.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

#include "base/error.h"

namespace gh::eval {

void FeatureStats::Add(const float* feature) {
  if (count_ == 0 && sum_.size() == 0) {
    sum_ = Eigen::VectorXd::Zero(dim_);
    sum_outer_ = Eigen::MatrixXd::Zero(dim_, dim_);
  }
  Eigen::VectorXd x(dim_);
  for (int i = 0; i < dim_; ++i) {
    if (!std::isfinite(feature[i])) throw Error("FeatureStats: feature value is not finite");
    x(i) = feature[i];
  }
  sum_ += x;
  sum_outer_.selfadjointView<Eigen::Lower>().rankUpdate(x);
  ++count_;
}

void FeatureStats::Add(const std::vector<float>& features, int count) {
  if (static_cast<int64_t>(features.size()) != static_cast<int64_t>(count) * dim_) {
    throw Error("FeatureStats: expected " + std::to_string(count) + " x " + std::to_string(dim_) +
                " values, got " + std::to_string(features.size()));
  }
  for (int i = 0; i < count; ++i) Add(features.data() + static_cast<size_t>(i) * dim_);
}

Eigen::VectorXd FeatureStats::Mean() const {
  if (count_ == 0) throw Error("FeatureStats: no samples");
  return sum_ / count_;
}

Eigen::MatrixXd FeatureStats::Covariance() const {
  if (count_ < 2) throw Error("FeatureStats: a covariance needs at least 2 samples");
  const Eigen::VectorXd mu = Mean();
  Eigen::MatrixXd outer = sum_outer_.selfadjointView<Eigen::Lower>();
  return (outer - count_ * mu * mu.transpose()) / (count_ - 1);
}

namespace {
// Symmetric PSD square root by eigen decomposition (negative round-off eigenvalues clamped to 0).
Eigen::MatrixXd SqrtPsd(const Eigen::MatrixXd& m) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (m + m.transpose()));
  const Eigen::VectorXd ev = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return es.eigenvectors() * ev.asDiagonal() * es.eigenvectors().transpose();
}
}  // namespace

double FrechetDistance(const Eigen::VectorXd& mu1, const Eigen::MatrixXd& sigma1,
                       const Eigen::VectorXd& mu2, const Eigen::MatrixXd& sigma2) {
  const int d = static_cast<int>(mu1.size());
  if (mu2.size() != d || sigma1.rows() != d || sigma1.cols() != d || sigma2.rows() != d ||
      sigma2.cols() != d) {
    throw Error("FrechetDistance: mean and covariance dimensions differ");
  }
  const Eigen::MatrixXd root1 = SqrtPsd(sigma1);
  const Eigen::MatrixXd inner = root1 * sigma2 * root1;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (inner + inner.transpose()),
                                                    Eigen::EigenvaluesOnly);
  const double trace_covmean = es.eigenvalues().cwiseMax(0.0).cwiseSqrt().sum();
  return (mu1 - mu2).squaredNorm() + sigma1.trace() + sigma2.trace() - 2.0 * trace_covmean;
}

double FrechetDistance(const FeatureStats& a, const FeatureStats& b) {
  return FrechetDistance(a.Mean(), a.Covariance(), b.Mean(), b.Covariance());
}

namespace {
void RequireSameShape(const Image& a, const Image& b, const char* what) {
  if (a.width != b.width || a.height != b.height || a.channels != b.channels || a.empty()) {
    throw Error(std::string(what) + ": images differ in size or channels (" +
                std::to_string(a.width) + "x" + std::to_string(a.height) + "x" +
                std::to_string(a.channels) + " vs " + std::to_string(b.width) + "x" +
                std::to_string(b.height) + "x" + std::to_string(b.channels) + ")");
  }
}
void RequireSameShape(const LabelImage& a, const LabelImage& b, const char* what) {
  if (a.width != b.width || a.height != b.height || a.data.empty()) {
    throw Error(std::string(what) + ": label images differ in size");
  }
}
void RequireSameSize(const LabelImage& labels, const Image& image, const char* what) {
  if (labels.width != image.width || labels.height != image.height) {
    throw Error(std::string(what) + ": the label image is " + std::to_string(labels.width) + "x" +
                std::to_string(labels.height) + ", the image " + std::to_string(image.width) + "x" +
                std::to_string(image.height));
  }
}
}  // namespace

double Psnr(const Image& a, const Image& b) {
  RequireSameShape(a, b, "Psnr");
  double se = 0.0;
  for (size_t i = 0; i < a.data.size(); ++i) {
    const double d = static_cast<double>(a.data[i]) - b.data[i];
    se += d * d;
  }
  const double mse = se / a.data.size();
  if (mse == 0.0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(1.0 / mse);
}

double Ssim(const Image& a, const Image& b) {
  RequireSameShape(a, b, "Ssim");
  constexpr int kRadius = 5;
  constexpr double kSigma = 1.5, kC1 = 0.01 * 0.01, kC2 = 0.03 * 0.03;
  if (a.width < 2 * kRadius + 1 || a.height < 2 * kRadius + 1) {
    throw Error("Ssim: images must be at least 11 x 11 pixels");
  }
  double w[2 * kRadius + 1], wsum = 0;
  for (int i = -kRadius; i <= kRadius; ++i)
    wsum += w[i + kRadius] = std::exp(-0.5 * i * i / (kSigma * kSigma));
  for (double& x : w) x /= wsum;
  const int W = a.width, H = a.height, C = a.channels;
  // Separable Gaussian filtering of x, y, x^2, y^2, xy; valid region only (as
  // skimage/pytorch-msssim).
  const int ow = W - 2 * kRadius, oh = H - 2 * kRadius;
  double total = 0.0;
  std::vector<double> tmp(5 * static_cast<size_t>(H) * ow);
  for (int c = 0; c < C; ++c) {
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < ow; ++x) {
        double s[5] = {0, 0, 0, 0, 0};
        for (int k = 0; k <= 2 * kRadius; ++k) {
          const double p = a.at(y, x + k, c), q = b.at(y, x + k, c);
          s[0] += w[k] * p;
          s[1] += w[k] * q;
          s[2] += w[k] * p * p;
          s[3] += w[k] * q * q;
          s[4] += w[k] * p * q;
        }
        for (int m = 0; m < 5; ++m) tmp[(static_cast<size_t>(m) * H + y) * ow + x] = s[m];
      }
    double channel_sum = 0.0;
    for (int y = 0; y < oh; ++y)
      for (int x = 0; x < ow; ++x) {
        double s[5] = {0, 0, 0, 0, 0};
        for (int k = 0; k <= 2 * kRadius; ++k)
          for (int m = 0; m < 5; ++m)
            s[m] += w[k] * tmp[(static_cast<size_t>(m) * H + y + k) * ow + x];
        const double mu_a = s[0], mu_b = s[1];
        const double var_a = s[2] - mu_a * mu_a, var_b = s[3] - mu_b * mu_b,
                     cov = s[4] - mu_a * mu_b;
        channel_sum += ((2 * mu_a * mu_b + kC1) * (2 * cov + kC2)) /
                       ((mu_a * mu_a + mu_b * mu_b + kC1) * (var_a + var_b + kC2));
      }
    total += channel_sum / (static_cast<double>(ow) * oh);
  }
  return total / C;
}

double LabelIou(const LabelImage& a, const LabelImage& b, int label) {
  RequireSameShape(a, b, "LabelIou");
  size_t inter = 0, uni = 0;
  for (size_t i = 0; i < a.data.size(); ++i) {
    const bool p = a.data[i] == label, q = b.data[i] == label;
    inter += p && q;
    uni += p || q;
  }
  return uni == 0 ? std::numeric_limits<double>::quiet_NaN() : static_cast<double>(inter) / uni;
}

RegionError SquaredErrorByLabel(const Image& a, const Image& b, const LabelImage& labels,
                                int num_labels) {
  RequireSameShape(a, b, "SquaredErrorByLabel");
  RequireSameSize(labels, a, "SquaredErrorByLabel");
  if (num_labels < 1) throw Error("SquaredErrorByLabel: num_labels must be >= 1");
  RegionError r;
  r.squared_error.assign(num_labels, 0.0);
  r.pixels.assign(num_labels, 0);
  const int c = a.channels;
  for (size_t p = 0; p < labels.data.size(); ++p) {
    const int label = labels.data[p];
    if (label >= num_labels) continue;
    double se = 0.0;
    for (int k = 0; k < c; ++k) {
      const double d = static_cast<double>(a.data[p * c + k]) - b.data[p * c + k];
      se += d * d;
    }
    r.squared_error[label] += se;
    ++r.pixels[label];
  }
  return r;
}

RegionColour MeanColourOfLabel(const Image& image, const LabelImage& labels, int label) {
  RequireSameSize(labels, image, "MeanColourOfLabel");
  RegionColour r;
  std::vector<double> sum(image.channels, 0.0);
  for (size_t p = 0; p < labels.data.size(); ++p) {
    if (labels.data[p] != label) continue;
    for (int k = 0; k < image.channels; ++k) sum[k] += image.data[p * image.channels + k];
    ++r.pixels;
  }
  if (r.pixels > 0) {
    for (double& v : sum) v /= static_cast<double>(r.pixels);
    r.mean = sum;
  }
  return r;
}

SilhouetteError CompareSilhouettes(const LabelImage& student_labels,
                                   const LabelImage& teacher_mask) {
  RequireSameShape(student_labels, teacher_mask, "CompareSilhouettes");
  double cover[2] = {0, 0}, cx[2] = {0, 0}, cy[2] = {0, 0};
  long spill = 0, spill_hair = 0, miss = 0;
  for (int y = 0; y < teacher_mask.height; ++y) {
    for (int x = 0; x < teacher_mask.width; ++x) {
      const size_t i = static_cast<size_t>(y) * teacher_mask.width + x;
      const bool s_in = student_labels.data[i] > 0, t_in = teacher_mask.data[i] > 127;
      spill += s_in && !t_in;
      spill_hair += s_in && !t_in && student_labels.data[i] == 2;
      miss += t_in && !s_in;
      for (int k = 0; k < 2; ++k) {
        if (k == 0 ? s_in : t_in) cover[k] += 1, cx[k] += x + 0.5, cy[k] += y + 0.5;
      }
    }
  }
  const double pixels = static_cast<double>(teacher_mask.data.size());
  SilhouetteError e;
  e.spill = spill / pixels, e.spill_hair = spill_hair / pixels, e.miss = miss / pixels;
  if (cover[0] > 0 && cover[1] > 0) {
    e.shift_x_px = cx[0] / cover[0] - cx[1] / cover[1];
    e.shift_y_px = cy[0] / cover[0] - cy[1] / cover[1];
  }
  return e;
}

double Correlation(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) throw Error("Correlation: the series have different lengths");
  const size_t n = a.size();
  if (n < 2) return std::numeric_limits<double>::quiet_NaN();
  double ma = 0, mb = 0;
  for (size_t i = 0; i < n; ++i) ma += a[i], mb += b[i];
  ma /= n, mb /= n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < n; ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  if (saa <= 0 || sbb <= 0) return std::numeric_limits<double>::quiet_NaN();
  return sab / std::sqrt(saa * sbb);
}

}  // namespace gh::eval
