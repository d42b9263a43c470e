// Many threads predicting with one shared const SvmModel give the same results as one thread, and
// concurrent trainings (each with its own worker threads) give the same model as a serial one.
// Run under ThreadSanitizer by `make test-tsan` (label "concurrency").
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "gsh/classifier.h"
#include "gsh/svm_training.h"

namespace gsh {
namespace {

double Uniform(std::mt19937_64& rng) { return (static_cast<double>(rng() >> 11) + 0.5) * 0x1.0p-53; }

struct Dataset {
  std::vector<std::vector<float>> features;
  std::vector<int> labels;
  std::vector<int> groups;
};

// Histograms around `classes` random prototypes; `objects` groups per class, `views` each.
Dataset MakeData(int classes, int objects, int views, int dims, std::uint64_t seed) {
  std::mt19937_64 proto_rng(77);
  std::vector<std::vector<double>> proto(static_cast<std::size_t>(classes),
                                         std::vector<double>(static_cast<std::size_t>(dims)));
  for (auto& p : proto) {
    for (double& x : p) x = 0.2 + Uniform(proto_rng) * (Uniform(proto_rng) < 0.25 ? 3.0 : 1.0);
  }
  std::mt19937_64 rng(seed);
  Dataset d;
  int group = 0;
  for (int o = 0; o < objects; ++o) {
    for (int c = 0; c < classes; ++c, ++group) {
      for (int v = 0; v < views; ++v) {
        std::vector<float> h;
        for (double x : proto[static_cast<std::size_t>(c)]) {
          h.push_back(static_cast<float>(x * -std::log(Uniform(rng))));
        }
        d.features.push_back(std::move(h));
        d.labels.push_back(c);
        d.groups.push_back(group);
      }
    }
  }
  return d;
}

struct Prediction {
  std::vector<double> probabilities;
  std::vector<double> decisions;
  int label = -1;
  bool operator==(const Prediction&) const = default;
};

std::vector<Prediction> PredictAll(const SvmModel& model, const Dataset& queries, std::string& error) {
  std::vector<Prediction> out;
  for (const auto& q : queries.features) {
    auto p = PredictProbabilities(model, q);
    auto d = PredictDecisionValues(model, q);
    auto l = PredictLabel(model, q);
    if (!p || !d || !l) {
      error = "prediction failed";
      return out;
    }
    out.push_back({*p, *d, *l});
  }
  return out;
}

class ClassifierConcurrency : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { SilenceLibsvmOutput(); }
};

TEST_F(ClassifierConcurrency, SharedModelPredictionsMatchSerial) {
  const Dataset train = MakeData(3, 4, 4, 40, 1);
  SvmTrainParams params;
  params.c_grid = {1.0, 10.0};
  params.gamma_factor_grid = {0.5, 1.0};
  auto trained = TrainSvm(train.features, train.labels, train.groups, params);
  ASSERT_TRUE(trained) << trained.error().message;
  const auto model = std::make_shared<const SvmModel>(std::move(*trained));
  const Dataset queries = MakeData(3, 2, 5, 40, 2);

  std::string serial_error;
  const auto serial = PredictAll(*model, queries, serial_error);
  ASSERT_TRUE(serial_error.empty());
  ASSERT_EQ(serial.size(), queries.features.size());

  constexpr int kThreads = 4;
  std::vector<std::vector<Prediction>> parallel(kThreads);
  std::vector<std::string> errors(kThreads);
  {
    std::vector<std::jthread> threads;
    for (int t = 0; t < kThreads; ++t) {
      threads.emplace_back([&, t] {
        const auto i = static_cast<std::size_t>(t);
        parallel[i] = PredictAll(*model, queries, errors[i]);
      });
    }
  }
  for (int t = 0; t < kThreads; ++t) {
    const auto i = static_cast<std::size_t>(t);
    EXPECT_TRUE(errors[i].empty()) << errors[i];
    EXPECT_TRUE(parallel[i] == serial) << "thread " << t << " differs from serial";
  }
}

TEST_F(ClassifierConcurrency, ConcurrentTrainingsMatchSerial) {
  const Dataset train = MakeData(3, 3, 4, 20, 3);
  SvmTrainParams params;
  params.c_grid = {1.0, 100.0};
  params.gamma_factor_grid = {0.5, 2.0};
  auto serial = TrainSvm(train.features, train.labels, train.groups, params);
  ASSERT_TRUE(serial) << serial.error().message;

  params.threads = 2;  // each training also runs its CV on two threads of its own
  constexpr int kThreads = 2;
  std::vector<Result<SvmModel>> parallel(kThreads);
  {
    std::vector<std::jthread> threads;
    for (int t = 0; t < kThreads; ++t) {
      threads.emplace_back([&, t] {
        parallel[static_cast<std::size_t>(t)] = TrainSvm(train.features, train.labels, train.groups, params);
      });
    }
  }
  for (const auto& m : parallel) {
    ASSERT_TRUE(m) << m.error().message;
    EXPECT_EQ(m->support_vectors, serial->support_vectors);
    EXPECT_EQ(m->coefficients, serial->coefficients);
    EXPECT_EQ(m->rho, serial->rho);
    EXPECT_EQ(m->prob_a, serial->prob_a);
    EXPECT_EQ(m->prob_b, serial->prob_b);
    EXPECT_EQ(m->kernel.gammas, serial->kernel.gammas);
  }
}

}  // namespace
}  // namespace gsh
