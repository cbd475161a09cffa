#pragma once
// How often the trainer draws each data set entry (issue 21). Uniform by default. With a balance
// exponent a > 0 each subject is drawn in proportion to density(its hair colour)^-a: the teacher's
// rare hair colours (grey and auburn, ~6 % of the latents each, and the lightest blond) are
// thresholds in the tail of one latent dimension each, and the student learns them per sample
// seen, so they come up more often (the reconstruction terms stay conditional on the latent).
// Near a threshold the student learns the draw-weighted mean colour, so a rare class drawn more
// often also spreads into its neighbours; the trainer can end the balance (balance_until_kimg) and
// draw uniformly at the decayed learning rates, which moves the boundaries back. Measured
// (docs/measurements.md, sessions 21-22): in the cpu profile (0.5 until 18 of 20 kimg) a gain; in
// quick a trade of the face and the segmentation for the hair.
#include <array>
#include <string>
#include <vector>

#include "io/dataset.h"

namespace gh::model {

using Rgb = std::array<double, 3>;

// Mean RGB over the hair pixels (segmentation label 2) of all views of each subject (a latent
// row), decoded at `resolution`; a subject with fewer than min_pixels hair pixels in all its views
// gets NaN. Needs the data set's segmentations. `threads` decode in parallel.
std::vector<Rgb> SubjectHairColours(const io::Dataset& dataset, int resolution, int threads,
                                    int min_pixels);

// Each colour's weight, density^-exponent, where the density is a Gaussian kernel estimate
// (bandwidth in RGB units) among all the finite colours; weights above max_ratio x the median are
// capped there, NaN colours get the median. Normalised to mean 1. Exponent 0: all 1.
std::vector<double> RarityWeights(const std::vector<Rgb>& colours, double bandwidth,
                                  double exponent, double max_ratio);

// The sampling weight of each entry: its subject's weight (so all 1 draws as uniform does).
std::vector<double> EntryWeights(const io::Dataset& dataset, const std::vector<double>& subject);

// Cumulative sums of weights (the form BatchEntries draws from).
std::vector<double> CumulativeWeights(const std::vector<double>& weights);

// A weight's cap, x the median: at most ten times the draws of a typical subject, so a few
// outliers (a lone light colour, a segmentation slip) cannot take over the batches.
constexpr double kBalanceMaxRatio = 10.0;

// The trainer's draw: the cumulative entry weights of the hair colour balance with this exponent
// and bandwidth (colours decoded at `resolution` by `threads`), and in *summary* a line on what it
// does (the weights' range and the share of draws the rarest tenth of the subjects get).
std::vector<double> HairColourBalanceDraw(const io::Dataset& dataset, int resolution,
                                          double exponent, double bandwidth, int threads,
                                          std::string* summary);

}  // namespace gh::model
