#pragma once
// Several views of one object (`gsh-client classify --fuse`): one answer from their answers. The
// server stays stateless; the client, which knows the files are views of one object, combines.

#include <cstddef>
#include <span>

#include "gsh/client/connection.h"
#include "gsh/v1/gsh.pb.h"

namespace gsh::client {

// A view's probability is floored at this before the product, so that one view's zero for a class
// (a probability rounded to nothing) cannot veto it against every other view.
inline constexpr double kFuseFloor = 1e-9;

// The product of the views' calibrated probabilities, renormalised: the views taken as independent
// given the class, under a uniform prior over the classes. labels: every class, best first (ties
// by name), at most top_k of them (0 = all); ood_score: the mean of the views' scores when every
// view has one (the mean separates unknown classes better than one view: README, "Viewpoints");
// unknown: that mean above `threshold` (0 or no scores: no decision); model_id: the views'.
// Each view must rank every class (requested with top_k 0) and all must name the same classes
// from one model: INVALID_ARGUMENT saying which view differs, or when no view is given.
CallResult<v1::ClassifyCloudResponse> FuseViews(std::span<const v1::ClassifyCloudResponse> views, double threshold,
                                                std::size_t top_k);

}  // namespace gsh::client
