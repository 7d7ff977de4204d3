#include "legswing/sih/imu_model.hpp"

namespace legswing {
namespace sih {

namespace {
bool finite(double x) { return x - x == 0.0; }
}  // namespace

bool imu_config_valid(const ImuModelConfig& c) {
  return c.period_ticks >= 1 && c.latency_ticks <= kMaxLatencyTicks && finite(c.theta_noise_sd) &&
         c.theta_noise_sd >= 0.0 && finite(c.omega_noise_sd) && c.omega_noise_sd >= 0.0 &&
         finite(c.theta_bias);
}

ImuModel::ImuModel(const ImuModelConfig& config)
    : cfg_(config), rng_(config.seed), hist_theta_{}, hist_omega_{}, hist_len_(0), hist_head_(0),
      held_{0.0, 0.0, false} {}

ImuSample ImuModel::read(uint32_t tick, double theta, double omega) {
  // A ring of the last latency + 1 true states (deque(maxlen=latency + 1)).
  const uint32_t cap = cfg_.latency_ticks + 1;
  if (hist_len_ < cap) {
    const uint32_t at = (hist_head_ + hist_len_) % cap;
    hist_theta_[at] = theta;
    hist_omega_[at] = omega;
    ++hist_len_;
  } else {
    hist_theta_[hist_head_] = theta;  // overwrite the oldest; the next one is now oldest
    hist_omega_[hist_head_] = omega;
    hist_head_ = (hist_head_ + 1) % cap;
  }
  if (tick % cfg_.period_ticks != 0) {
    held_.fresh = false;
    return held_;
  }
  double n_theta, n_omega;
  gaussian_pair(&rng_, &n_theta, &n_omega);
  const double th = hist_theta_[hist_head_];
  const double om = hist_omega_[hist_head_];
  held_ = {th + cfg_.theta_bias + n_theta * cfg_.theta_noise_sd, om + n_omega * cfg_.omega_noise_sd,
           true};
  return held_;
}

}  // namespace sih
}  // namespace legswing
