// Eval-document reader (cpo-compare): parse, validate, and build the tables from the document.
#include "fuzz_target.hpp"
#include "core/json.hpp"
#include "eval/comparison.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return cpo::fuzz::run_one([&] {
    const cpo::json document = cpo::parse_json(cpo::fuzz::as_text(data, size), "fuzz.json");
    cpo::eval::validate_eval_document(document, "fuzz.json");
    const std::vector<cpo::eval::EvalDocument> documents{{"method", "fuzz.json", document}};
    const cpo::eval::Comparison comparison = cpo::eval::compare(documents, {});
    (void)cpo::eval::comparison_markdown(comparison);
    (void)cpo::eval::comparison_csv(comparison);
  });
}
