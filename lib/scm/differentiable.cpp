#include "scm/differentiable.hpp"

#include <algorithm>
#include <stdexcept>

namespace cpo::scm {

TrainableMechanism make_trainable(const Mechanism& mechanism, const std::string& name) {
  TrainableMechanism trainable;
  trainable.mechanism = mechanism;
  const auto p = static_cast<Eigen::Index>(mechanism.parents.size());
  switch (mechanism.type) {
    case MechanismType::linear:
    case MechanismType::threshold:
      trainable.coef = {name + "/coef", mechanism.coef, nn::Matrix::Zero(p, 1)};
      trainable.intercept = {name + "/intercept", nn::Matrix::Constant(1, 1, mechanism.intercept),
                             nn::Matrix::Zero(1, 1)};
      break;
    case MechanismType::product:
      trainable.scale = {name + "/scale", nn::Matrix::Constant(1, 1, mechanism.scale), nn::Matrix::Zero(1, 1)};
      break;
    case MechanismType::mlp:
      if (mechanism.network.layers.empty())
        throw std::invalid_argument("mlp mechanism '" + name + "' has no weights to train");
      break;
    case MechanismType::custom:
      throw std::invalid_argument("custom mechanism '" + name + "' (" + mechanism.function +
                                  ") has no trainable parameters");
  }
  return trainable;
}

std::vector<nn::Parameter*> TrainableMechanism::parameters() {
  switch (mechanism.type) {
    case MechanismType::linear:
    case MechanismType::threshold:
      return {&coef, &intercept};
    case MechanismType::product:
      return {&scale};
    case MechanismType::mlp:
      return mechanism.network.parameters();
    case MechanismType::custom:
      break;
  }
  return {};
}

nn::Var TrainableMechanism::forward(nn::Tape& tape, nn::Var parents) {
  const Eigen::Index n = parents.rows();
  switch (mechanism.type) {
    case MechanismType::linear:
    case MechanismType::threshold: {
      const nn::Var bias = nn::broadcast_rows(tape.parameter(intercept), n);
      if (mechanism.parents.empty()) return bias;
      return nn::matmul(parents, tape.parameter(coef)) + bias;
    }
    case MechanismType::product: {
      nn::Var value = nn::broadcast_rows(tape.parameter(scale), n);
      for (const std::string& factor : mechanism.factors) {
        const auto it = std::find(mechanism.parents.begin(), mechanism.parents.end(), factor);
        value = nn::mul(value, nn::slice_cols(parents, it - mechanism.parents.begin(), 1));
      }
      return value;
    }
    case MechanismType::mlp:
      return mechanism.network.forward(tape, parents);
    case MechanismType::custom:
      break;
  }
  throw std::invalid_argument("custom mechanisms are not differentiable");
}

Mechanism TrainableMechanism::trained() const {
  Mechanism out = mechanism;
  if (mechanism.type == MechanismType::linear || mechanism.type == MechanismType::threshold) {
    out.coef = coef.value.col(0);
    out.intercept = intercept.value(0, 0);
  } else if (mechanism.type == MechanismType::product) {
    out.scale = scale.value(0, 0);
  }
  return out;
}

}  // namespace cpo::scm
