// CSV reader (cpo-scm fit/do --data): header, cells, numbers.
#include "fuzz_target.hpp"
#include "scm/table.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return cpo::fuzz::run_one([&] {
    const cpo::scm::Table table = cpo::scm::parse_csv(std::string(cpo::fuzz::as_text(data, size)), "fuzz.csv");
    (void)cpo::scm::format_csv(table);
  });
}
