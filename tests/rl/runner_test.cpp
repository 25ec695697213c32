#include <gtest/gtest.h>

#include <atomic>
#include <numeric>
#include <stdexcept>

#include "core/thread_pool.hpp"
#include "line_world.hpp"
#include "rl/normalize.hpp"
#include "rl/vector_env.hpp"

namespace cpo::rl {
namespace {

TEST(ThreadPool, CoversTheRangeWithTheSameStaticChunks) {
  for (int threads : {1, 2, 3}) {
    ThreadPool pool(threads);
    EXPECT_EQ(pool.size(), threads);
    for (std::size_t n : {std::size_t{1}, std::size_t{2}, std::size_t{7}, std::size_t{100}}) {
      std::vector<int> owner(n, -1), hits(n, 0);
      pool.parallel_for(n, [&](std::size_t begin, std::size_t end) {
        for (std::size_t i = begin; i < end; ++i) {
          ++hits[i];
          owner[i] = static_cast<int>(begin);
        }
      });
      const std::size_t chunks = std::min<std::size_t>(static_cast<std::size_t>(threads), n);
      for (std::size_t i = 0; i < n; ++i) {
        EXPECT_EQ(hits[i], 1);
        // Chunk k starts at k·n/T: the owner of i is the largest such start <= i.
        std::size_t expected_begin = 0;
        for (std::size_t k = 0; k < chunks; ++k) {
          if (k * n / chunks <= i) expected_begin = k * n / chunks;
        }
        EXPECT_EQ(owner[i], static_cast<int>(expected_begin));
      }
    }
  }
}

TEST(ThreadPool, RethrowsAWorkerException) {
  ThreadPool pool(2);
  EXPECT_THROW(pool.parallel_for(10,
                                 [](std::size_t begin, std::size_t) {
                                   if (begin > 0) throw std::runtime_error("boom");
                                 }),
               std::runtime_error);
  std::atomic<int> sum = 0;
  pool.parallel_for(10, [&](std::size_t begin, std::size_t end) { sum += static_cast<int>(end - begin); });
  EXPECT_EQ(sum.load(), 10);  // still usable
}

std::vector<std::unique_ptr<Env>> line_worlds(int n) {
  testing::register_line_world();
  std::vector<std::unique_ptr<Env>> envs;
  for (int i = 0; i < n; ++i) envs.push_back(make_env("line_world"));
  return envs;
}

TEST(VectorEnv, AutoResetsAndKeepsTheFinalObservation) {
  VectorEnv envs(line_worlds(2), 11, nullptr);
  envs.reset();
  Eigen::MatrixXd actions(2, 1);
  actions << 2, 1;  // env 0 pushes right until x >= 1; env 1 stays until the time limit
  VectorStep step;
  std::vector<EpisodeRecord> finished;
  bool saw_termination = false, saw_truncation = false;
  for (int t = 0; t < 25; ++t) {
    envs.step(actions, step, finished);
    if (step.terminated[0]) {
      saw_termination = true;
      EXPECT_GE(step.final_obs(0, 0), 1.0);
      EXPECT_LT(std::abs(step.obs(0, 0)), 0.31);  // the first obs of the next episode
    }
    if (step.truncated[1]) {
      saw_truncation = true;
      EXPECT_EQ(t, 24);
    }
  }
  EXPECT_TRUE(saw_termination);
  EXPECT_TRUE(saw_truncation);
  ASSERT_GE(finished.size(), 2u);
  EXPECT_EQ(finished.front().env_index, 0u);
  EXPECT_TRUE(finished.front().terminated);
  EXPECT_DOUBLE_EQ(finished.back().episode_return, -0.25);
  EXPECT_EQ(finished.back().length, 25);
}

TEST(VectorEnv, SameSeedSameTrajectoryForAnyThreadCountAndRestoreReplays) {
  auto run = [](ThreadPool* pool, int steps) {
    VectorEnv envs(line_worlds(5), 3, pool);
    envs.reset();
    VectorStep step;
    std::vector<EpisodeRecord> finished;
    Rng rng(9);
    Eigen::MatrixXd actions(5, 1);
    for (int t = 0; t < steps; ++t) {
      for (int i = 0; i < 5; ++i) actions(i, 0) = static_cast<double>(rng.below(3));
      envs.step(actions, step, finished);
    }
    return std::pair{envs.observations(), envs.state()};
  };
  ThreadPool pool(2);
  const auto [obs_inline, state_inline] = run(nullptr, 60);
  const auto [obs_pooled, state_pooled] = run(&pool, 60);
  EXPECT_EQ(obs_inline, obs_pooled);
  EXPECT_EQ(state_inline.state_hashes, state_pooled.state_hashes);
  EXPECT_EQ(state_inline.episodes, state_pooled.episodes);
  EXPECT_NE(episode_seed(3, 0, 0), episode_seed(3, 1, 0));
  EXPECT_NE(episode_seed(3, 0, 0), episode_seed(3, 0, 1));

  VectorEnv restored(line_worlds(5), 3, nullptr);
  restored.restore(state_inline);
  EXPECT_EQ(restored.observations(), obs_inline);
  EXPECT_EQ(restored.state().state_hashes, state_inline.state_hashes);

  VectorEnv::State corrupted = state_inline;
  corrupted.state_hashes[2] ^= 1;
  EXPECT_THROW(restored.restore(corrupted), std::runtime_error);
}

TEST(Normalize, RunningMomentsMatchTheBatchMoments) {
  RunningMeanStd stats(2);
  Eigen::MatrixXd all(6, 2);
  all << 1, 10, 2, 20, 3, 30, 4, 40, 5, 50, 6, 60;
  stats.update(all.topRows(2));
  stats.update(all.bottomRows(4));
  // Gymnasium starts from count 1e-4 with mean 0, var 1, so the moments are those of the data
  // up to O(1e-4).
  EXPECT_NEAR(stats.mean(0), 3.5, 1e-3);
  EXPECT_NEAR(stats.mean(1), 35.0, 1e-2);
  EXPECT_NEAR(stats.var(0), 17.5 / 6.0, 1e-3);
  EXPECT_NEAR(stats.count, 6.0001, 1e-12);

  ObservationNormalizer normalizer(2, true);
  Eigen::MatrixXd out;
  normalizer.update_and_normalize(all, out);
  EXPECT_NEAR(out.col(0).mean(), 0.0, 1e-3);
  EXPECT_NEAR(std::sqrt(out.col(1).array().square().mean()), 1.0, 1e-3);
  Eigen::MatrixXd far(1, 2);
  far << 1e6, -1e6;
  EXPECT_DOUBLE_EQ(normalizer.normalize(far)(0, 0), 10.0);  // clipped to ±10
  EXPECT_DOUBLE_EQ(normalizer.normalize(far)(0, 1), -10.0);

  ObservationNormalizer off(2, false);
  off.update_and_normalize(all, out);
  EXPECT_EQ(out, all);
}

TEST(Normalize, RewardScalingDividesByTheReturnStd) {
  RewardScaler scaler(1, 0.5, true);
  Eigen::VectorXd reward(1);
  std::vector<bool> not_done{false};
  double last = 0.0;
  for (int t = 0; t < 200; ++t) {
    reward(0) = 4.0;
    scaler.update_and_scale(reward, not_done);
    last = reward(0);
  }
  // The discounted return converges to 4 / (1 - 0.5) = 8, so its variance is small and the
  // scaled reward is 4 / sqrt(var + 1e-8).
  EXPECT_NEAR(scaler.discounted_returns(0), 8.0, 1e-9);
  EXPECT_NEAR(last, std::min(10.0, 4.0 / std::sqrt(scaler.stats.var(0) + 1e-8)), 1e-9);
  reward(0) = 4.0;
  scaler.update_and_scale(reward, std::vector<bool>{true});
  EXPECT_DOUBLE_EQ(scaler.discounted_returns(0), 4.0);  // termination restarts the return
}

}  // namespace
}  // namespace cpo::rl
