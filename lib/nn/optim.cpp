#include "nn/optim.hpp"

#include <cmath>
#include <stdexcept>

#include "core/error.hpp"

namespace cpo::nn {

Adam::Adam(const AdamDef& def_, std::span<Parameter* const> params) : def(def_) {
  for (const Parameter* p : params) {
    first_moment.push_back(Matrix::Zero(p->value.rows(), p->value.cols()));
    second_moment.push_back(Matrix::Zero(p->value.rows(), p->value.cols()));
  }
}

void Adam::step(std::span<Parameter* const> params) {
  if (params.size() != first_moment.size())
    throw std::invalid_argument("cpo::nn::Adam::step: parameter list differs from the one Adam was built for");
  ++steps;
  const double t = static_cast<double>(steps);
  const double bias_correction1 = 1.0 - std::pow(def.beta1, t);
  const double sqrt_bias_correction2 = std::sqrt(1.0 - std::pow(def.beta2, t));
  const double step_size = def.lr / bias_correction1;
  for (std::size_t k = 0; k < params.size(); ++k) {
    Parameter& p = *params[k];
    Matrix& m = first_moment[k];
    Matrix& v = second_moment[k];
    if (p.grad.rows() != m.rows() || p.grad.cols() != m.cols() || p.value.size() != m.size())
      throw std::invalid_argument("cpo::nn::Adam::step: gradient of " + p.name + " has the wrong shape");
    // One pass over the four arrays (three Eigen statements made three): the same operations
    // per element in the same order, so the same values (the build contracts no FMAs). The
    // compiler vectorizes it (CMakeLists.txt builds this file with -fno-math-errno).
    const double b1 = def.beta1, b2 = def.beta2, c1 = 1.0 - def.beta1, c2 = 1.0 - def.beta2, eps = def.eps;
    const double* g = p.grad.data();
    double* mp = m.data();
    double* vp = v.data();
    double* x = p.value.data();
    for (Index i = 0, n = m.size(); i < n; ++i) {
      mp[i] = b1 * mp[i] + c1 * g[i];
      vp[i] = b2 * vp[i] + c2 * (g[i] * g[i]);
      x[i] -= step_size * mp[i] / (std::sqrt(vp[i]) / sqrt_bias_correction2 + eps);
    }
  }
}

double clip_grad_norm(std::span<Parameter* const> params, double max_norm) {
  double squared = 0.0;
  for (const Parameter* p : params) squared += p->grad.squaredNorm();
  const double norm = std::sqrt(squared);
  // The 1e-6 keeps the scale finite for a zero gradient (as in PyTorch's clip_grad_norm_).
  const double scale = max_norm / (norm + 1e-6);
  if (scale < 1.0)
    for (Parameter* p : params) p->grad *= scale;
  return norm;
}

void zero_grad(std::span<Parameter* const> params) {
  for (Parameter* p : params) p->grad.setZero(p->value.rows(), p->value.cols());
}

void store_adam(TensorArchive& archive, const Adam& adam, std::span<Parameter* const> params, const std::string& prefix) {
  if (params.size() != adam.first_moment.size())
    throw std::invalid_argument("cpo::nn::store_adam: parameter list differs from the one Adam was built for");
  for (std::size_t k = 0; k < params.size(); ++k) {
    archive.tensors[prefix + "/m/" + params[k]->name] = adam.first_moment[k];
    archive.tensors[prefix + "/v/" + params[k]->name] = adam.second_moment[k];
  }
  archive.meta[prefix]["steps"] = adam.steps;
}

void restore_adam(const TensorArchive& archive, Adam& adam, std::span<Parameter* const> params,
                  const std::string& prefix, const std::string& source) {
  const auto steps = archive.meta.find(prefix);
  if (steps == archive.meta.end() || !steps->is_object() || !steps->contains("steps") ||
      !(*steps)["steps"].is_number_integer())
    throw InputError(source, "/meta/" + prefix + "/steps", "the optimizer's step count (an integer)");
  Adam restored;
  restored.def = adam.def;
  restored.steps = (*steps)["steps"].get<std::int64_t>();
  for (const Parameter* p : params) {
    const Index rows = p->value.rows(), cols = p->value.cols();
    restored.first_moment.push_back(require_tensor(archive, prefix + "/m/" + p->name, rows, cols, source));
    restored.second_moment.push_back(require_tensor(archive, prefix + "/v/" + p->name, rows, cols, source));
  }
  adam = std::move(restored);
}

}  // namespace cpo::nn
