// SCM spec loader: parse, validate, and round-trip (save -> load must succeed for anything loaded).
#include <cstdlib>

#include "fuzz_target.hpp"
#include "core/json.hpp"
#include "scm/scm.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return cpo::fuzz::run_one([&] {
    const cpo::scm::Scm scm = cpo::scm::load_scm(cpo::parse_json(cpo::fuzz::as_text(data, size), "fuzz.json"), "fuzz.json");
    const cpo::json saved = cpo::scm::scm_to_json(scm);
    try {
      cpo::scm::load_scm(cpo::parse_json(saved.dump(), "saved.json"), "saved.json");
    } catch (const cpo::InputError&) {
      std::abort();  // a spec that loads must save into one that loads again
    }
  });
}
