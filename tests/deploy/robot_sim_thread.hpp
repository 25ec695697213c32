#pragma once
// A RobotSim (cpo-robot-sim's library code) running on its own thread for the duration of a
// test: the far side of real pseudo-terminals.
#include <memory>
#include <thread>

#include "deploy/robot_sim.hpp"

namespace cpo::deploy::testing {

class RobotSimThread {
 public:
  explicit RobotSimThread(const RobotSimOptions& options = {})
      : sim_(std::make_unique<RobotSim>(options)), thread_([this] { sim_->run(); }) {}
  ~RobotSimThread() {
    sim_->request_stop();
    thread_.join();
  }
  RobotSim& sim() { return *sim_; }
  RobotSim* operator->() { return sim_.get(); }

 private:
  std::unique_ptr<RobotSim> sim_;
  std::thread thread_;
};

}  // namespace cpo::deploy::testing
