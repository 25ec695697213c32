#pragma once
/// The whole neural-network engine: autodiff tape, layers, distributions, optimizers, archives.
#include "nn/archive.hpp"
#include "nn/distributions.hpp"
#include "nn/layers.hpp"
#include "nn/optim.hpp"
#include "nn/tape.hpp"
