// The serial link's latencies over a real pseudo-terminal pair on this machine:
//   BM_SerialCycle          one control cycle's traffic with the OpenCR model (cpo-robot-sim's
//                           code) on its own thread: the read of 10..181 + the cmd_velocity write,
//                           p50/p99 over the iterations (counters, microseconds)
//   BM_LdsPacketToTurn      the last packet of a turn written to the pty -> the turn assembled
//                           by the reader on the other side, p50/p99
//   BM_StatusParser, BM_LdsReader   parser throughput over in-memory bytes (no pty)
// Run: build/bin/bench_deploy_serial_link (scripts/bench.sh); docs/deploy.md has the figures.
#include <benchmark/benchmark.h>
#include <pty.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <thread>
#include <vector>

#include "deploy/dynamixel.hpp"
#include "deploy/lds_stream.hpp"
#include "deploy/opencr.hpp"
#include "deploy/robot_sim.hpp"
#include "deploy/serial_port.hpp"
#include "deploy/target.hpp"

namespace {

using namespace cpo::deploy;

void report_percentiles(benchmark::State& state, std::vector<double>& seconds) {
  if (seconds.empty()) return;
  std::sort(seconds.begin(), seconds.end());
  const auto at = [&](double q) { return seconds[static_cast<std::size_t>(q * static_cast<double>(seconds.size() - 1))]; };
  state.counters["p50_us"] = at(0.50) * 1e6;
  state.counters["p99_us"] = at(0.99) * 1e6;
  state.counters["max_us"] = seconds.back() * 1e6;
}

void BM_SerialCycle(benchmark::State& state) {
  RobotSim sim(RobotSimOptions{});
  std::thread board([&] { sim.run(); });
  {
    SerialPort port = SerialPort::open(sim.opencr_path(), 1000000);
    dxl::Master master(port);
    const auto cmd = opencr::encode_cmd_velocity(0.0, 0.0);
    std::vector<double> cycles;
    for (auto _ : state) {
      const double start = now_s();
      benchmark::DoNotOptimize(master.read(opencr::kId, opencr::kReadStart, opencr::kReadLength));
      master.write(opencr::kId, opencr::addr_cmd_velocity, cmd);
      cycles.push_back(now_s() - start);
    }
    report_percentiles(state, cycles);
    state.counters["timeouts"] = static_cast<double>(master.stats().timeouts);
  }
  sim.request_stop();
  board.join();
}
BENCHMARK(BM_SerialCycle)->Iterations(2000)->Unit(benchmark::kMicrosecond)->UseRealTime();

void BM_LdsPacketToTurn(benchmark::State& state) {
  int master_fd = -1, slave_fd = -1;
  char name[256] = {};
  if (::openpty(&master_fd, &slave_fd, name, nullptr, nullptr) != 0) {
    state.SkipWithError("openpty failed");
    return;
  }
  ::close(slave_fd);
  SerialPort sensor = SerialPort::adopt(master_fd, "lidar pty");
  SerialPort port = SerialPort::open(name, 230400, "--lidar");
  namespace lds01 = cpo::envs::navigation::lds01;
  lds01::Scan scan;
  for (int k = 0; k < lds01::kBeams; ++k) scan.range_mm[k] = static_cast<std::uint16_t>(500 + k);
  const auto turn = lds01::encode_scan(scan);
  const std::span<const std::uint8_t> head(turn.data(), lds01::kScanBytes - lds01::kPacketBytes);
  const std::span<const std::uint8_t> last(turn.data() + head.size(), lds01::kPacketBytes);
  LdsStreamReader reader;
  std::array<std::uint8_t, 4096> chunk{};
  std::vector<double> latencies;
  for (auto _ : state) {
    state.PauseTiming();
    sensor.write_all(head, 1.0);
    while (reader.stats().packets % lds01::kPackets != lds01::kPackets - 1) {
      reader.feed(std::span(chunk).first(port.read_some(chunk, 1.0)), now_s());
    }
    state.ResumeTiming();
    const double start = now_s();
    const std::uint64_t turns = reader.stats().turns;
    sensor.write_all(last, 1.0);
    while (reader.stats().turns == turns) reader.feed(std::span(chunk).first(port.read_some(chunk, 1.0)), now_s());
    latencies.push_back(reader.scan_stamp_s() - start);
  }
  report_percentiles(state, latencies);
}
BENCHMARK(BM_LdsPacketToTurn)->Iterations(500)->Unit(benchmark::kMicrosecond)->UseRealTime();

void BM_StatusParser(benchmark::State& state) {
  std::vector<std::uint8_t> block(opencr::kReadLength, 0xFF);  // worst case for stuffing
  const std::vector<std::uint8_t> packet = dxl::encode_status(opencr::kId, 0, block);
  dxl::PacketParser parser;
  for (auto _ : state) {
    parser.feed(packet);
    benchmark::DoNotOptimize(parser.next());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * packet.size()));
}
BENCHMARK(BM_StatusParser);

void BM_LdsReader(benchmark::State& state) {
  cpo::envs::navigation::lds01::Scan scan;
  const auto turn = cpo::envs::navigation::lds01::encode_scan(scan);
  LdsStreamReader reader;
  for (auto _ : state) benchmark::DoNotOptimize(reader.feed(turn, 0.0));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * turn.size()));
}
BENCHMARK(BM_LdsReader);

}  // namespace

BENCHMARK_MAIN();
