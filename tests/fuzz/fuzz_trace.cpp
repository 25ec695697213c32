// cpo-deploy's audit-trace reader (--replay FILE): one line, every field checked.
#include "deploy/trace.hpp"
#include "fuzz_target.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return cpo::fuzz::run_one([&] {
    const cpo::deploy::TraceRecord record = cpo::deploy::parse_trace_line(cpo::fuzz::as_text(data, size), "fuzz.jsonl");
    (void)cpo::deploy::trace_record_to_json(record).dump();
  });
}
