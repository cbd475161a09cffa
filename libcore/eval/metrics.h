#pragma once
// Image metrics (PSNR, SSIM, mask IoU, segmentation IoU) and the Frechet distance between feature
// distributions, as the field computes them (pytorch-fid / StyleGAN's metric code).
#include <Eigen/Core>
#include <string>
#include <vector>

#include "base/image.h"

namespace gh::eval {

// Running mean and covariance of feature vectors (double precision, unbiased covariance as
// numpy.cov with rowvar=False).
class FeatureStats {
 public:
  explicit FeatureStats(int dim = 0) : dim_(dim) {}
  void Add(const float* feature);                           // one vector of `dim` values
  void Add(const std::vector<float>& features, int count);  // count x dim, row-major
  int Count() const { return count_; }
  int Dim() const { return dim_; }
  Eigen::VectorXd Mean() const;
  Eigen::MatrixXd Covariance() const;

 private:
  int dim_;
  int count_ = 0;
  Eigen::VectorXd sum_;
  Eigen::MatrixXd sum_outer_;
};

// ||mu1 - mu2||^2 + tr(S1 + S2 - 2 (S1 S2)^(1/2)). The trace of the matrix square root is taken as
// tr((S1^(1/2) S2 S1^(1/2))^(1/2)), which has the same eigenvalues as (S1 S2)^(1/2) but is
// symmetric, so it is computed by eigen decomposition without complex round-off.
double FrechetDistance(const Eigen::VectorXd& mu1, const Eigen::MatrixXd& sigma1,
                       const Eigen::VectorXd& mu2, const Eigen::MatrixXd& sigma2);
double FrechetDistance(const FeatureStats& a, const FeatureStats& b);

// Peak signal-to-noise ratio in dB for images in [0, 1] (infinite for identical images).
double Psnr(const Image& a, const Image& b);
// Structural similarity (Wang et al. 2004): Gaussian window sigma 1.5 (11 taps), K1 0.01, K2 0.03,
// data range 1, computed per channel on the valid region and averaged.
double Ssim(const Image& a, const Image& b);
// (Mask IoU: MaskIou in base/image.h.)
// IoU of one label between two label images (NaN when the label is in neither).
double LabelIou(const LabelImage& a, const LabelImage& b, int label);

// Where two images differ: the squared error summed over all channels of the pixels of each label
// of `labels` (labels 0 .. size-1; pixels of larger labels are not counted), and the pixel counts.
struct RegionError {
  std::vector<double> squared_error;  // per label, summed over pixels and channels
  std::vector<long> pixels;           // per label
};
RegionError SquaredErrorByLabel(const Image& a, const Image& b, const LabelImage& labels,
                                int num_labels);

// Mean colour (per channel) of the pixels of `image` whose label is `label`, and their count
// (an empty vector when there are none): what a region looks like on average, e.g. the hair colour.
struct RegionColour {
  std::vector<double> mean;  // per channel; empty when pixels == 0
  long pixels = 0;
};
RegionColour MeanColourOfLabel(const Image& image, const LabelImage& labels, int label);

// How a student's silhouette (labels > 0) differs from a teacher's mask (pixels > 127), as shares
// of the image.
struct SilhouetteError {
  double spill = 0;       // the student covers, the teacher does not
  double spill_hair = 0;  // the part of the spill the student labels 2 (hair)
  double miss = 0;        // the teacher covers, the student does not
  double shift_x_px = 0;  // student's mask centroid minus the teacher's, pixels (0 if one is empty)
  double shift_y_px = 0;
};
SilhouetteError CompareSilhouettes(const LabelImage& student_labels,
                                   const LabelImage& teacher_mask);

// Pearson correlation of two equally long series (NaN when either is constant or n < 2).
double Correlation(const std::vector<double>& a, const std::vector<double>& b);

}  // namespace gh::eval
